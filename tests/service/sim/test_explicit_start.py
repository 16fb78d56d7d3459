"""``POST /v1/episodes`` with an explicit ``start_scene`` (scene frame), over a real Redis."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav.clients.sim import SimClient
from objnav.contracts.sim import EpisodeMetrics, ScenePose, SimError
from objnav.errors import ObjnavError
from objnav.store import Store
from objnav.testing import RedisServer
from services.sim.core.agent import AgentState
from services.sim.core.meshes import BUILDERS
from services.sim.local import LocalSimClient
from services.sim.world import World, check_start

SCENE = "procgen:3"


def _world(client: TestClient) -> World:
    world: World = client.app.state.world  # type: ignore[attr-defined]
    return world


def _metrics(client: TestClient, episode_id: str) -> EpisodeMetrics:
    return EpisodeMetrics.model_validate(client.get(f"/v1/episodes/{episode_id}/metrics").json())


def _error(response: object, status: int, code: str) -> None:
    assert response.status_code == status, response.text  # type: ignore[attr-defined]
    assert response.json()["error"]["code"] == code  # type: ignore[attr-defined]


def test_an_explicit_start_is_used_as_given(client: TestClient, store: Store) -> None:
    drawn = client.post("/v1/episodes", json={"scene": SCENE, "goal": "bed", "episode_index": 4}).json()
    drawn_start = _metrics(client, drawn["episode_id"]).start_scene
    assert drawn_start is not None
    # the drawn start given back explicitly: the same episode, the same first frame
    body = {"scene": SCENE, "goal": "bed", "start_scene": drawn_start.model_dump()}
    again = client.post("/v1/episodes", json=body)
    assert again.status_code == 201, again.text
    m = _metrics(client, again.json()["episode_id"])
    assert m.start_scene == drawn_start
    assert m.geodesic_start_m == _metrics(client, drawn["episode_id"]).geodesic_start_m
    first = store.get_frame(drawn["frame_key"], ["rgb"])["rgb"]
    assert np.array_equal(store.get_frame(again.json()["frame_key"], ["rgb"])["rgb"], first)
    # another navigable cell, another heading: the episode starts there, its pose at the origin
    nav = _world(client).scene(SCENE).nav
    rows, cols = np.nonzero(nav.navigable)
    x, y = nav.frame.xy_of(int(rows[len(rows) // 3]), int(cols[len(cols) // 3]))
    moved = {"x_m": x, "y_m": y, "yaw_rad": 2.0}
    r = client.post("/v1/episodes", json={"scene": SCENE, "goal": "bed", "start_scene": moved})
    assert r.status_code == 201, r.text
    pose = r.json()["pose"]
    assert (pose["x_m"], pose["y_m"], pose["heading_rad"]) == (0.0, 0.0, 0.0)
    eid = r.json()["episode_id"]
    client.post(f"/v1/episodes/{eid}/actions", json={"action": "stop"})
    m = _metrics(client, eid)
    assert m.start_scene == ScenePose(**moved) and m.done and math.isfinite(m.geodesic_start_m)


def test_bad_starts_are_typed_and_store_nothing(client: TestClient, store: Store) -> None:
    nav = _world(client).scene(SCENE).nav
    rows, cols = np.nonzero(~nav.navigable)
    wall_x, wall_y = nav.frame.xy_of(int(rows[len(rows) // 2]), int(cols[len(cols) // 2]))
    before = sorted(store.redis.keys("objnav:*"))

    def post(start: dict[str, object], goal: str = "bed") -> object:
        return client.post("/v1/episodes", json={"scene": SCENE, "goal": goal, "start_scene": start})

    _error(post({"x_m": wall_x, "y_m": wall_y, "yaw_rad": 0.0}), 422, "START_NOT_NAVIGABLE")
    _error(post({"x_m": 1e3, "y_m": 0.0, "yaw_rad": 0.0}), 422, "START_NOT_NAVIGABLE")
    _error(post({"x_m": 1e6, "y_m": 0.0, "yaw_rad": 0.0}), 422, "VALIDATION_ERROR")  # beyond any scene
    _error(post({"x_m": 0.0, "y_m": 0.0}), 422, "VALIDATION_ERROR")
    _error(post({"x_m": "here", "y_m": 0.0, "yaw_rad": 0.0}), 422, "VALIDATION_ERROR")
    nan = b'{"scene": "procgen:3", "goal": "bed", "start_scene": {"x_m": NaN, "y_m": 0, "yaw_rad": 0}}'
    r = client.post("/v1/episodes", content=nan, headers={"content-type": "application/json"})
    _error(r, 422, "VALIDATION_ERROR")
    held = _world(client).scene(SCENE).scene.categories()
    absent = next(c for c in sorted(BUILDERS) if c not in held)  # a known category this house lacks
    x, y = nav.frame.xy_of(*map(int, np.argwhere(nav.navigable)[0]))
    _error(post({"x_m": x, "y_m": y, "yaw_rad": 0.0}, goal=absent), 422, "GOAL_NOT_IN_SCENE")
    assert sorted(store.redis.keys("objnav:*")) == before


def test_a_start_the_goal_cannot_be_reached_from_is_refused(client: TestClient) -> None:
    loaded = _world(client).scene(SCENE)
    x, y = loaded.nav.frame.xy_of(*map(int, np.argwhere(loaded.nav.navigable)[0]))
    unreachable = np.full(loaded.nav.navigable.shape, np.inf)  # a goal field no cell reaches
    with pytest.raises(ObjnavError) as info:
        check_start(loaded, unreachable, "bed", AgentState(x, y, 0.0))
    assert info.value.code == SimError.GOAL_UNREACHABLE_FROM_START and info.value.status == 422


def test_clients_take_the_same_start(client: TestClient, redis_server: RedisServer) -> None:
    nav = _world(client).scene(SCENE).nav
    x, y = nav.frame.xy_of(*map(int, np.argwhere(nav.navigable)[len(np.argwhere(nav.navigable)) // 2]))
    start = ScenePose(x_m=x, y_m=y, yaw_rad=-1.0)
    http = SimClient(client)  # type: ignore[arg-type]  # TestClient is an httpx.Client
    step = http.create_episode(SCENE, "bed", start_scene=start)
    assert http.metrics(step.episode_id).start_scene == start
    with pytest.raises(ObjnavError) as info:
        http.create_episode(SCENE, "bed", start_scene=ScenePose(x_m=1e3, y_m=0.0, yaw_rad=0.0))
    assert info.value.code == SimError.START_NOT_NAVIGABLE
    local = LocalSimClient(world=_world(client))
    local_step = local.create_episode(SCENE, "bed", start_scene=start)
    assert local.metrics(local_step.episode_id).start_scene == start
    assert local.state(local_step.episode_id).start == AgentState(x, y, -1.0)
    with pytest.raises(ObjnavError) as info:
        local.create_episode(SCENE, "bed", episode_id="off", start_scene=ScenePose(x_m=1e3, y_m=0, yaw_rad=0))
    assert info.value.code == SimError.START_NOT_NAVIGABLE
    with pytest.raises(ObjnavError):
        local.state("off")  # nothing was kept
