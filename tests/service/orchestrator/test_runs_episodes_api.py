"""``POST /v1/runs`` with Habitat episodes inline (the orchestrator app in process, a real Redis).

The simulator app runs in process (it converts the episodes into their scenes); the services the
run's workers would call point at a closed port: these tests are about what is queued and what is
refused, not about running the episodes (tests/service/orchestrator/test_eval_episodes_file.py
runs one)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from fastapi.testclient import TestClient

from objnav.clients.sim import SimClient
from objnav.store import Store
from objnav.testing import free_port
from services.orchestrator import app as orchestrator_app
from services.orchestrator.app import create_app
from services.orchestrator.settings import OrchestratorSettings
from services.sim.app import create_app as create_sim_app
from services.sim.gibson.episodes import HouseTasks, generate_episodes, write_habitat_episodes
from services.sim.settings import SimSettings

HOUSE = "gibson:Allensville"


@pytest.fixture(scope="module")
def episodes(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    houses = HouseTasks()
    path = tmp_path_factory.mktemp("episodes") / "two.json"
    write_habitat_episodes(path, generate_episodes([HOUSE], seed=5, per_house=2, houses=houses), houses)
    raw: list[dict[str, Any]] = json.loads(path.read_text())["episodes"]
    return raw


@pytest.fixture
def client(redis_url: str, monkeypatch: pytest.MonkeyPatch) -> Iterator[TestClient]:
    """The orchestrator app with the simulator app in process (it converts the episodes: the
    orchestrator reads no house data); the services the workers would call are absent."""
    dead = f"http://127.0.0.1:{free_port()}"  # never a real service (one may run on the default ports)
    settings = OrchestratorSettings(
        redis_url=redis_url,
        sim_url=dead,
        mapper_url=dead,
        detector_url=dead,
        scorer_url=dead,
        planner_url=dead,
        request_timeout_s=1.0,
    )
    with TestClient(create_sim_app(SimSettings(redis_url=redis_url))) as sim_http:

        @contextmanager
        def sim_only(_: OrchestratorSettings, in_process: bool) -> Iterator[SimClient]:
            yield SimClient(sim_http)

        monkeypatch.setattr(orchestrator_app, "sim_only", sim_only)
        with TestClient(create_app(settings)) as c:
            yield c


def _body(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "episodes": episodes,
        "policies": ["nearest-frontier", "random-walk"],
        "detector": "ground-truth",
        "max_steps": 5,
    }


def test_inline_episodes_are_queued_once_per_policy(
    client: TestClient, store: Store, episodes: list[dict[str, Any]]
) -> None:
    r = client.post("/v1/runs", json=_body(episodes))
    assert r.status_code == 202, r.text
    status = r.json()
    assert status["total"] == 4
    config = store.get_json(f"objnav:run:{status['run_id']}:config")
    assert config["request"]["episodes"] == episodes and config["total"] == 4
    again = client.post("/v1/runs", json=_body(episodes))
    assert again.status_code == 202 and again.json()["run_id"] == status["run_id"]  # re-posting resumes
    other = client.post("/v1/runs", json=_body(episodes[:1]))
    assert other.json()["run_id"] != status["run_id"] and other.json()["total"] == 2


def test_bad_inline_episodes_are_typed_and_queue_nothing(
    client: TestClient, store: Store, episodes: list[dict[str, Any]]
) -> None:
    off_floor = {**episodes[1], "start_position": [60.0, episodes[1]["start_position"][1], 60.0]}
    r = client.post("/v1/runs", json=_body([episodes[0], off_floor]))
    assert r.status_code == 422, r.text
    error = r.json()["error"]
    assert error["code"] == "GIBSON_EPISODE_INVALID"
    assert error["message"].startswith("episodes episode 1 (episode_id 1):")
    assert "off the navigable floor" in error["message"]
    unknown = {**episodes[0], "scene_id": "gibson_semantic/Atlantis.glb"}
    assert client.post("/v1/runs", json=_body([unknown])).json()["error"]["code"] == "UNKNOWN_SCENE"
    twice = client.post("/v1/runs", json=_body([episodes[0], episodes[0]]))
    assert twice.status_code == 422 and twice.json()["error"]["code"] == "DUPLICATE_EPISODE"
    bad: list[dict[str, Any]] = [{"episodes": []}, {"policies": ["nearest-frontier"]}, {"episodes": [3]}]
    for body in bad:
        r = client.post("/v1/runs", json=body)
        assert r.status_code == 422 and r.json()["error"]["code"] == "VALIDATION_ERROR", r.text
    assert store.redis.keys("objnav:run*") == []
