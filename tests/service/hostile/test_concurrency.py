"""Concurrent calls for one episode lose no update (planner, mapper, sim), and a sim action retried
after a lost reply is idempotent. Two app instances share one Redis, as two replicas would."""

from __future__ import annotations

import json
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.contracts.planner import PLANNER_STATE_FIELD, PLANNER_STATE_PART
from objnav.geometry import MapGeometry
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store
from objnav.testing import RedisServer
from services.mapper.app import create_app as mapper_app
from services.mapper.settings import MapperSettings
from services.planner.app import create_app as planner_app
from services.planner.settings import PlannerSettings
from services.sim.app import create_app as sim_app
from services.sim.settings import SimSettings

PARALLEL = 20
POSE = {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}


@pytest.fixture
def replicas(request: pytest.FixtureRequest, redis_url: str) -> Iterator[tuple[TestClient, TestClient]]:
    make, settings = request.param
    with (
        TestClient(make(settings(redis_url=redis_url))) as one,
        TestClient(make(settings(redis_url=redis_url))) as two,
    ):
        yield one, two


@pytest.mark.parametrize("replicas", [(planner_app, PlannerSettings)], indirect=True)
def test_twenty_parallel_plans_for_one_episode_lose_no_update(
    replicas: tuple[TestClient, TestClient], store: Store
) -> None:
    layout = LayoutMap.empty(MapGeometry(160, 0.05))
    layout.explored[:] = True
    store.update_versioned(keys.episode("ep", MAP_PART), lambda _: layout.to_fields())
    goal = {"kind": "point", "cells": [[80, 120]]}

    def plan(step: int) -> int:
        body = {"episode_id": "ep", "pose": POSE, "goal": goal, "step": step}
        return replicas[step % 2].post("/v1/plan", json=body).status_code

    with ThreadPoolExecutor(PARALLEL) as pool:
        statuses = list(pool.map(plan, range(PARALLEL)))
    assert statuses == [200] * PARALLEL
    blob = store.redis.hget(keys.episode("ep", PLANNER_STATE_PART), PLANNER_STATE_FIELD)
    assert json.loads(blob)["steps"] == PARALLEL  # type: ignore[arg-type]  # was 6 of 20 before


@pytest.mark.parametrize("replicas", [(mapper_app, MapperSettings)], indirect=True)
def test_twenty_parallel_observations_for_one_episode_lose_no_update(
    replicas: tuple[TestClient, TestClient], store: Store
) -> None:
    depth = np.full((48, 64), 2.0, np.float32)
    for i in range(PARALLEL):
        store.put_frame(
            f"ep-s{i:04d}",
            {"depth": depth},
            {"episode_id": "ep", "camera": {"width_px": 64, "height_px": 48}},
        )

    def observe(i: int) -> tuple[int, int]:
        body = {"frame_key": f"ep-s{i:04d}", "pose": POSE, "teleport": True}
        answer = replicas[i % 2].post("/v1/episodes/ep/observations", json=body)
        return answer.status_code, answer.json().get("observation_index", -1)

    with ThreadPoolExecutor(PARALLEL) as pool:
        answers = list(pool.map(observe, range(PARALLEL)))
    assert [status for status, _ in answers] == [200] * PARALLEL
    assert sorted(index for _, index in answers) == list(range(PARALLEL))  # each counted once


@pytest.fixture(scope="module")
def sims(redis_server: RedisServer) -> Iterator[tuple[TestClient, TestClient]]:
    with (
        TestClient(sim_app(SimSettings(redis_url=redis_server.url))) as one,
        TestClient(sim_app(SimSettings(redis_url=redis_server.url))) as two,
    ):
        yield one, two


def test_a_replayed_action_answers_the_same_and_is_not_taken_twice(
    sims: tuple[TestClient, TestClient],
) -> None:
    one, two = sims
    created = one.post("/v1/episodes", json={"scene": "procgen:5", "goal": "bed"}).json()
    eid = created["episode_id"]
    first = one.post(f"/v1/episodes/{eid}/actions", json={"action": "move_forward", "step": 0})
    assert first.status_code == 200 and first.json()["step"] == 1
    replay = two.post(
        f"/v1/episodes/{eid}/actions", json={"action": "move_forward", "step": 0}
    )  # the reply was lost
    assert replay.status_code == 200 and replay.json() == first.json()
    assert one.get(f"/v1/episodes/{eid}").json()["step"] == 1
    other = one.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left", "step": 0})
    ahead = one.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left", "step": 5})
    for refused in (other, ahead):
        assert refused.status_code == 409 and refused.json()["error"]["code"] == "STEP_MISMATCH"
    nxt = two.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left", "step": 1})
    assert nxt.status_code == 200 and nxt.json()["step"] == 2


def test_twenty_parallel_actions_with_step_ids_take_each_step_once(
    sims: tuple[TestClient, TestClient], store: Store
) -> None:
    eid = sims[0].post("/v1/episodes", json={"scene": "procgen:5", "goal": "bed"}).json()["episode_id"]

    def act(i: int) -> tuple[int, str]:
        answer = sims[i % 2].post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left", "step": 0})
        return answer.status_code, answer.json().get("error", {}).get("code", "")

    with ThreadPoolExecutor(PARALLEL) as pool:
        answers = list(pool.map(act, range(PARALLEL)))
    assert {code for status, code in answers if status != 200} <= {"EPISODE_BUSY"}
    assert any(status == 200 for status, _ in answers)
    assert sims[0].get(f"/v1/episodes/{eid}").json()["step"] == 1  # taken once, however many got through
