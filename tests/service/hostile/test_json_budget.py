"""JSON bodies within the byte limit but with too many values are refused before parsing (issue 20).

Parsed JSON costs 35-80 bytes of memory per value: 400,000 goal cells in 3.6 MB (under the 4 MiB
JSON limit) cost 48 MiB to parse before pydantic could count them. The edge bounds the values on
the raw bytes first (``max_json_values``) and answers a typed 413.
"""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.geometry import MapGeometry
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.settings import DEFAULT_MAX_JSON_VALUES
from objnav.store import Store
from services.orchestrator.app import create_app as orchestrator_app
from services.orchestrator.settings import OrchestratorSettings
from services.planner.app import create_app as planner_app
from services.planner.settings import PlannerSettings

POSE = {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}


def plan_body(cells: int) -> str:
    goal = {"kind": "point", "cells": [[80, 90]] * cells}
    return json.dumps({"episode_id": "ep-1", "pose": POSE, "goal": goal})


def refused_for_values(response: object) -> dict[str, object]:
    assert response.status_code == 413  # type: ignore[attr-defined]
    error: dict[str, object] = response.json()["error"]  # type: ignore[attr-defined]
    assert error["code"] == "PAYLOAD_TOO_LARGE"
    assert "values" in str(error["message"])
    return error


@pytest.fixture
def planner(redis_url: str, store: Store) -> Iterator[TestClient]:
    layout = LayoutMap.empty(MapGeometry(160, 0.05))
    layout.explored[:] = True
    store.update_versioned(keys.episode("ep-1", MAP_PART), lambda _: layout.to_fields())
    with TestClient(planner_app(PlannerSettings(redis_url=redis_url))) as client:
        yield client


def test_400_000_goal_cells_under_the_byte_limit_are_a_413_on_their_values(planner: TestClient) -> None:
    body = plan_body(400_000)
    assert len(body) < PlannerSettings().max_json_body_bytes  # the byte limit alone lets it through
    answer = planner.post("/v1/plan", content=body, headers={"content-type": "application/json"})
    error = refused_for_values(answer)
    assert error["details"] == {"limit_values": DEFAULT_MAX_JSON_VALUES}


@pytest.mark.parametrize(
    "content_type", [None, "application/merge-patch+json", "Application/JSON; charset=utf-8"]
)
def test_every_body_fastapi_parses_as_json_is_counted(planner: TestClient, content_type: str | None) -> None:
    headers = {"content-type": content_type} if content_type else {}
    answer = planner.post("/v1/plan", content=plan_body(100_000), headers=headers)
    refused_for_values(answer)


def test_a_chunked_json_body_is_counted_too(planner: TestClient) -> None:
    body = plan_body(100_000).encode()

    def chunks() -> Iterator[bytes]:
        for start in range(0, len(body), 65536):
            yield body[start : start + 65536]

    answer = planner.post("/v1/plan", content=chunks(), headers={"content-type": "application/json"})
    refused_for_values(answer)


def test_the_largest_goal_the_planner_accepts_is_within_the_budget(planner: TestClient) -> None:
    json_type = {"content-type": "application/json"}
    answer = planner.post("/v1/plan", content=plan_body(10_000), headers=json_type)
    assert answer.status_code == 200, answer.text
    one_more = planner.post("/v1/plan", content=plan_body(10_001), headers=json_type)
    assert one_more.status_code == 422  # the contract's own bound, after parsing


def test_the_budget_is_a_setting(redis_url: str) -> None:
    settings = OrchestratorSettings(redis_url=redis_url, max_json_values=1_000)
    scenes = ",".join(f"procgen:{seed}" for seed in range(600))  # one string: 600 commas, 2 values
    with TestClient(orchestrator_app(settings)) as client:
        answer = client.post("/v1/runs", json={"scenes": scenes})
        assert refused_for_values(answer)["details"] == {"limit_values": 1_000}
        episodes = [{"episode_id": str(i)} for i in range(100)]  # 300 values: within the budget
        small = client.post("/v1/runs", json={"episodes": episodes})
        assert small.status_code != 413
