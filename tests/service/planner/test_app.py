"""The planner app in-process (lifespan running) against a real Redis."""

from __future__ import annotations

import json
from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.clients.planner import PlannerClient
from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import (
    PLANNER_STATE_PART,
    Goal,
    GoalKind,
    InlinePlanRequest,
    PlannerError,
    PlanOptions,
    PlanRequest,
    PlanStatus,
)
from objnav.encoding import ARRAY_MEDIA_TYPE, encode_array
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store
from services.planner.app import create_app
from services.planner.settings import PlannerSettings
from tests.unit.planner.kinematics import step

GEO = MapGeometry(160, 0.05)
C = GEO.size_cells // 2
EPISODE = "ep-1"


def corridor_map() -> LayoutMap:
    layout = LayoutMap.empty(GEO)
    layout.obstacle[C - 10, :] = True
    layout.obstacle[C + 10, :] = True
    layout.explored[C - 10 : C + 11, :] = True
    return layout


def put_map(store: Store, layout: LayoutMap, episode: str = EPISODE) -> None:
    store.update_versioned(keys.episode(episode, MAP_PART), lambda _: layout.to_fields())


def request(pose: Pose, cells: list[list[int]], collided: bool = False, **kw: object) -> PlanRequest:
    return PlanRequest(
        episode_id=EPISODE, pose=pose, goal=Goal(kind=GoalKind.OBJECT, cells=cells), collided=collided, **kw
    )


@pytest.fixture
def client(redis_url: str) -> Iterator[TestClient]:
    with TestClient(create_app(PlannerSettings(redis_url=redis_url))) as test_client:
        yield test_client


@pytest.fixture
def planner(client: TestClient) -> PlannerClient:
    return PlannerClient(client)


def state_bytes(store: Store) -> bytes | None:
    return store.redis.hget(keys.episode(EPISODE, PLANNER_STATE_PART), "state")  # type: ignore[return-value]


def test_an_episode_over_http_walks_the_corridor_and_stops(planner: PlannerClient, store: Store) -> None:
    layout = corridor_map()
    put_map(store, layout)
    pose, collided, actions = Pose(x_m=-2.0, y_m=0.0, heading_rad=0.0), False, []
    for _ in range(40):
        answer = planner.plan(request(pose, [[C, C + 50]], collided))
        actions.append(answer.action)
        if answer.action == Action.STOP:
            break
        pose, collided = step(layout.obstacle, GEO, pose, answer.action)
    assert actions[-1] == Action.STOP and set(actions[:-1]) == {Action.MOVE_FORWARD}
    assert (
        answer.status == PlanStatus.REACHED and answer.remaining_m is not None and answer.remaining_m < 0.25
    )
    assert answer.map_version == 1
    state = json.loads(state_bytes(store) or b"{}")
    assert state["steps"] == len(actions) and state["last_action"] == "stop"


def test_any_replica_serves_any_step_collisions_live_in_redis(redis_url: str, store: Store) -> None:
    layout = corridor_map()
    put_map(store, layout)
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    settings = PlannerSettings(redis_url=redis_url)
    with TestClient(create_app(settings)) as one, TestClient(create_app(settings)) as two:
        first = PlannerClient(one).plan(request(pose, [[C, C + 40]]))
        assert first.action == Action.MOVE_FORWARD
        # The sim blocked the move; the other replica, with an empty cache, hears of it.
        second = PlannerClient(two).plan(request(pose, [[C, C + 40]], collided=True))
    assert second.collision_cells_marked > 0 and second.failed_moves == 1 and second.recomputed
    cells = {tuple(c) for c in json.loads(state_bytes(store) or b"{}")["collision_cells"]}
    assert (C, C + 4) in cells
    assert not cells & {tuple(c) for c in second.path_cells}


def test_goal_in_metres_and_the_debug_picture(planner: PlannerClient, store: Store) -> None:
    put_map(store, corridor_map())
    with pytest.raises(ObjnavError) as err:
        planner.debug_png(EPISODE)
    assert err.value.code == PlannerError.PLAN_NOT_FOUND
    body = PlanRequest(
        episode_id=EPISODE,
        pose=Pose(x_m=1.0, y_m=0.0, heading_rad=0.0),
        goal=Goal(kind=GoalKind.FRONTIER, xy_m=[(-2.0, 0.0)]),
    )
    answer = planner.plan(body)
    assert answer.action in (Action.TURN_LEFT, Action.TURN_RIGHT) and answer.status == PlanStatus.MOVING
    assert answer.path_cells[-1][1] < C - 20
    png = planner.debug_png(EPISODE)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 1000
    planner.reset(EPISODE)
    assert state_bytes(store) is None


def test_inline_map_plans_without_redis_map_and_keeps_state_under_its_episode(
    planner: PlannerClient, store: Store
) -> None:
    layout = corridor_map()
    body = InlinePlanRequest(
        episode_id="inline-1",
        pose=Pose(x_m=-2.0, y_m=0.0, heading_rad=0.0),
        goal=Goal(kind=GoalKind.OBJECT, cells=[(C, C + 50)]),
        options=PlanOptions(window_margin_cells=0),
    )
    answer = planner.plan_inline(body, layout)
    assert answer.action == Action.MOVE_FORWARD and answer.map_version is None
    # 90 cells to the goal less its 10-cell dilation; FMM rounds the disk edge by half a cell.
    assert answer.remaining_m == pytest.approx((90 - 10) * 0.05, abs=0.03)
    assert store.exists(keys.episode("inline-1", PLANNER_STATE_PART))
    stateless = planner.plan_inline(body.model_copy(update={"episode_id": None}), layout)
    assert stateless.action == Action.MOVE_FORWARD


def test_inline_map_as_uint8_zeros_and_ones_as_the_mapper_serves_it(client: TestClient) -> None:
    layout = corridor_map()
    array = np.stack([layout.obstacle, layout.explored, layout.collision]).astype(np.uint8)
    answer = _inline(client, encode_array(array))
    assert answer["http_status"] == 200 and answer["action"] == "move_forward", answer


@pytest.mark.parametrize(
    ("change", "status", "code"),
    [
        ({"goal": {"kind": "object", "cells": [[C, 999]]}}, 422, PlannerError.GOAL_OUTSIDE_MAP),
        ({"goal": {"kind": "object", "xy_m": [[100.0, 0.0]]}}, 422, PlannerError.GOAL_OUTSIDE_MAP),
        ({"pose": {"x_m": 50.0, "y_m": 0.0, "heading_rad": 0.0}}, 422, PlannerError.POSE_OUTSIDE_MAP),
        ({"episode_id": "nope"}, 404, PlannerError.MAP_NOT_FOUND),
        ({"episode_id": "bad id!"}, 422, "VALIDATION_ERROR"),
        ({"goal": {"kind": "object", "cells": [[1, 2]], "xy_m": [[0.0, 0.0]]}}, 422, "VALIDATION_ERROR"),
        ({"goal": {"kind": "object", "cells": []}}, 422, "VALIDATION_ERROR"),
        ({"goal": {"kind": "door", "cells": [[1, 2]]}}, 422, "VALIDATION_ERROR"),
        ({"pose": {"x_m": "nan", "y_m": 0.0, "heading_rad": 0.0}}, 422, "VALIDATION_ERROR"),
        ({"options": {"step_cells": 0}}, 422, "VALIDATION_ERROR"),
    ],
)
def test_bad_plan_requests_are_typed_4xx_and_leave_state_unchanged(
    client: TestClient, store: Store, change: dict, status: int, code: str
) -> None:
    put_map(store, corridor_map())
    good = {
        "episode_id": EPISODE,
        "pose": {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0},
        "goal": {"kind": "object", "cells": [[C, C + 40]]},
    }
    assert client.post("/v1/plan", json=good).status_code == 200
    before = state_bytes(store)
    response = client.post("/v1/plan", json={**good, **change, "collided": True})
    assert response.status_code == status, response.text
    assert response.json()["error"]["code"] == code and response.json()["error"]["message"]
    assert state_bytes(store) == before


def test_no_traversable_area_and_wrong_media_types(client: TestClient, store: Store) -> None:
    layout = LayoutMap.empty(GEO)
    layout.obstacle[:] = True
    put_map(store, layout)
    body = {
        "episode_id": EPISODE,
        "pose": {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0},
        "goal": {"kind": "object", "cells": [[C, C + 40]]},
    }
    response = client.post("/v1/plan", json=body)
    assert (
        response.status_code == 422 and response.json()["error"]["code"] == PlannerError.NO_TRAVERSABLE_AREA
    )
    assert state_bytes(store) is None
    response = client.post("/v1/plan", content=json.dumps(body), headers={"content-type": "text/plain"})
    assert response.status_code == 415
    response = client.post("/v1/plan/inline", json=body)
    assert response.status_code == 415 and response.json()["error"]["code"] == "UNSUPPORTED_MEDIA_TYPE"


def _inline(client: TestClient, map_blob: bytes | None, body: object = None) -> dict:
    request_json = json.dumps(
        body
        or {
            "episode_id": EPISODE,
            "pose": {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0},
            "goal": {"kind": "object", "cells": [[C, C + 40]]},
        }
    )
    files = {"map": ("map", map_blob, ARRAY_MEDIA_TYPE)} if map_blob is not None else None
    response = client.post(
        "/v1/plan/inline", data={"request": request_json}, files=files or {"x": ("x", b"")}
    )
    return {**response.json(), "http_status": response.status_code}


@pytest.mark.parametrize(
    ("array_or_blob", "status", "code"),
    [
        (np.zeros((3, 160, 160), np.float32), 422, PlannerError.INVALID_MAP),
        (np.full((3, 160, 160), 2, np.uint8), 422, PlannerError.INVALID_MAP),
        (np.zeros((2, 160, 160), bool), 422, PlannerError.INVALID_MAP),
        (np.zeros((3, 160, 120), bool), 422, PlannerError.INVALID_MAP),
        (np.zeros((3, 8, 8), bool), 422, PlannerError.INVALID_MAP),
        (b"not an array at all", 400, "MALFORMED_ARRAY"),
        (None, 422, "VALIDATION_ERROR"),
    ],
)
def test_bad_inline_maps_are_typed_4xx_and_leave_state_unchanged(
    client: TestClient, store: Store, array_or_blob: object, status: int, code: str
) -> None:
    blob = encode_array(array_or_blob) if isinstance(array_or_blob, np.ndarray) else array_or_blob
    answer = _inline(client, blob)  # type: ignore[arg-type]
    assert answer["http_status"] == status and answer["error"]["code"] == code, answer
    assert state_bytes(store) is None


def test_bad_inline_request_part_is_a_validation_error(client: TestClient) -> None:
    blob = encode_array(np.zeros((3, 160, 160), bool))
    answer = _inline(client, blob, {"pose": {"x_m": 0.0}})
    assert answer["http_status"] == 422 and answer["error"]["code"] == "VALIDATION_ERROR"
    assert "invalid request part" in answer["error"]["message"]


def test_redis_down_is_a_typed_503_not_a_hang() -> None:
    from objnav.testing import RedisServer

    server = RedisServer()
    server.start()
    try:
        settings = PlannerSettings(redis_url=server.url, redis_timeout_s=0.5)
        with TestClient(create_app(settings)) as client:
            server.kill()
            body = {
                "episode_id": EPISODE,
                "pose": {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0},
                "goal": {"kind": "object", "cells": [[C, C + 40]]},
            }
            response = client.post("/v1/plan", json=body)
            assert response.status_code == 503 and response.json()["error"]["code"] == "STORE_UNAVAILABLE"
    finally:
        server.stop()
