"""Run requests are bounded before any scene is loaded or any job is queued."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from objnav.contracts.orchestrator import MAX_RUN_EPISODES, MAX_RUN_SCENES
from objnav.store import Store
from objnav.testing import free_port
from services.orchestrator.app import create_app
from services.orchestrator.evaluation import parse_scenes
from services.orchestrator.settings import OrchestratorSettings


@pytest.fixture
def client(redis_url: str) -> Iterator[TestClient]:
    # No sim runs at this URL: a request that got as far as loading a scene would be a 503.
    settings = OrchestratorSettings(redis_url=redis_url, sim_url=f"http://127.0.0.1:{free_port()}")
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def typed(response: object) -> tuple[int, str]:
    body = response.json()  # type: ignore[attr-defined]
    assert set(body["error"]) == {"code", "message", "details"}
    return response.status_code, body["error"]["code"]  # type: ignore[attr-defined]


def test_twenty_thousand_listed_scenes_are_refused_and_nothing_is_queued(
    client: TestClient, store: Store
) -> None:
    scenes = ",".join(f"procgen:{seed}" for seed in range(20_000))
    answer = client.post("/v1/runs", json={"scenes": scenes})
    assert typed(answer) == (422, "RUN_TOO_LARGE")
    assert answer.json()["error"]["details"]["limit"] == MAX_RUN_SCENES
    assert store.redis.keys("objnav:run*") == []


def test_a_run_over_the_episode_limit_is_refused_from_its_request_alone(
    client: TestClient, store: Store
) -> None:
    body = {"scenes": "procgen:0-9999", "episodes_per_goal": 2, "policies": ["llm-frontier", "random-walk"]}
    answer = client.post("/v1/runs", json=body)
    assert typed(answer) == (422, "RUN_TOO_LARGE")
    assert answer.json()["error"]["details"] == {"episodes": 240_000, "limit": MAX_RUN_EPISODES}
    assert store.redis.keys("objnav:run*") == []


def test_duplicate_scenes_count_once() -> None:
    assert parse_scenes("procgen:1, procgen:2,procgen:1," + "procgen:2," * 20_000) == [
        "procgen:1",
        "procgen:2",
    ]


def test_policies_must_be_distinct_and_run_ids_valid(client: TestClient) -> None:
    repeated = client.post("/v1/runs", json={"scenes": "procgen:1", "policies": ["random-walk"] * 2})
    assert typed(repeated) == (422, "VALIDATION_ERROR")
    assert typed(client.post("/v1/runs", json={"scenes": "procgen:1", "run_id": "a b"})) == (
        422,
        "VALIDATION_ERROR",
    )
