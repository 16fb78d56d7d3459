"""Hostile input at every service's edge: each listed input of issue 20 answers a typed 4xx.

The inputs that used to give 500 (OverflowError, OSError), the decompression bombs, the
unbounded names and the frame rewrite, each against the real app in-process and a real Redis.
"""

from __future__ import annotations

import json
from collections.abc import Iterator

import lz4.frame
import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.encoding import _PREFIX, ARRAY_MEDIA_TYPE, MAGIC, encode_array
from objnav.geometry import MapGeometry
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store
from services.mapper.app import create_app as mapper_app
from services.mapper.settings import MapperSettings
from services.orchestrator.app import create_app as orchestrator_app
from services.orchestrator.settings import OrchestratorSettings
from services.planner.app import create_app as planner_app
from services.planner.settings import PlannerSettings

ARRAY = {"content-type": ARRAY_MEDIA_TYPE}
POSE = {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}
ARRAY_LIMIT_BYTES = 1_000_000


def forged(shape: list[int], dtype: str = "<f4", payload: bytes = b"x", codec: int = 1) -> bytes:
    """An array body whose header claims ``shape`` over a tiny payload."""
    itemsize = np.dtype(dtype).itemsize
    nbytes = itemsize
    for side in shape:
        nbytes *= side
    header = json.dumps({"dtype": dtype, "shape": shape, "nbytes": nbytes}).encode()
    return _PREFIX.pack(MAGIC, 1, codec, len(header)) + header + payload


def bomb(shape: tuple[int, ...], dtype: str = "float32") -> bytes:
    """A true LZ4 bomb: zeros of ``shape`` compress about 250:1."""
    return encode_array(np.zeros(shape, dtype))


def typed(response: object) -> tuple[int, str]:
    body = response.json()  # type: ignore[attr-defined]
    assert set(body["error"]) == {"code", "message", "details"}
    return response.status_code, body["error"]["code"]  # type: ignore[attr-defined]


@pytest.fixture
def orchestrator(redis_url: str) -> Iterator[TestClient]:
    settings = OrchestratorSettings(redis_url=redis_url, max_array_bytes=ARRAY_LIMIT_BYTES)
    with TestClient(orchestrator_app(settings)) as client:
        yield client


@pytest.fixture
def planner(redis_url: str, store: Store) -> Iterator[TestClient]:
    geometry = MapGeometry(160, 0.05)
    layout = LayoutMap.empty(geometry)
    layout.explored[:] = True
    store.update_versioned(keys.episode("ep-1", MAP_PART), lambda _: layout.to_fields())
    settings = PlannerSettings(
        redis_url=redis_url, max_array_bytes=ARRAY_LIMIT_BYTES, max_json_body_bytes=50_000
    )
    with TestClient(planner_app(settings)) as client:
        yield client


@pytest.fixture
def mapper(redis_url: str) -> Iterator[TestClient]:
    with TestClient(mapper_app(MapperSettings(redis_url=redis_url))) as client:
        yield client


# -- the six former 500s ---------------------------------------------------------------------------
def test_a_goal_cell_of_2_pow_63_is_a_422(planner: TestClient) -> None:
    goal = {"kind": "point", "cells": [[2**63, 0]]}
    answer = planner.post("/v1/plan", json={"episode_id": "ep-1", "pose": POSE, "goal": goal})
    assert typed(answer) == (422, "VALIDATION_ERROR")
    inside = planner.post(
        "/v1/plan", json={"episode_id": "ep-1", "pose": POSE, "goal": {"kind": "point", "cells": [[80, 90]]}}
    )
    assert inside.status_code == 200  # the same map, a goal in range: planned


@pytest.mark.parametrize("field", ["x_m", "y_m", "heading_rad"])
@pytest.mark.parametrize("value", [1e308, -1e308, 1e5])
def test_a_huge_planner_pose_is_a_422(planner: TestClient, field: str, value: float) -> None:
    goal = {"kind": "point", "cells": [[80, 90]]}
    pose = {**POSE, field: value}
    answer = planner.post("/v1/plan", json={"episode_id": "ep-1", "pose": pose, "goal": goal})
    assert typed(answer) == (422, "VALIDATION_ERROR")


def test_a_huge_goal_point_is_a_422(planner: TestClient) -> None:
    goal = {"kind": "point", "xy_m": [[1e308, 0.0]]}
    answer = planner.post("/v1/plan", json={"episode_id": "ep-1", "pose": POSE, "goal": goal})
    assert typed(answer) == (422, "VALIDATION_ERROR")


def test_a_huge_mapper_pose_is_a_422(mapper: TestClient, store: Store) -> None:
    store.put_frame("f1", {"depth": np.ones((48, 64), np.float32)}, {"episode_id": "e"})
    pose = {**POSE, "x_m": 1e308}
    answer = mapper.post("/v1/episodes/e/observations", json={"frame_key": "f1", "pose": pose})
    assert typed(answer) == (422, "VALIDATION_ERROR")
    assert typed(mapper.get("/v1/episodes/e/frontiers")) == (404, "EPISODE_NOT_FOUND")  # nothing stored


def test_a_forged_2_pow_31_square_header_is_refused_before_decoding(orchestrator: TestClient) -> None:
    answer = orchestrator.put("/v1/frames/f1/depth", content=forged([2**31, 2**31]), headers=ARRAY)
    assert typed(answer) == (422, "ARRAY_SPEC_MISMATCH")
    assert typed(orchestrator.get("/v1/frames/f1")) == (404, "KEY_NOT_FOUND")


# -- decompression bombs and size caps ---------------------------------------------------------------
def test_a_bomb_within_the_side_limit_but_over_the_array_cap_is_a_413(orchestrator: TestClient) -> None:
    body = bomb((1000, 1000))  # 4 MB of zeros in about 16 kB
    assert len(body) < 50_000
    answer = orchestrator.put("/v1/frames/f2/depth", content=body, headers=ARRAY)
    assert typed(answer) == (413, "PAYLOAD_TOO_LARGE")
    small = orchestrator.put("/v1/frames/f2/depth", content=bomb((400, 400)), headers=ARRAY)
    assert small.status_code == 201  # 640 kB decoded: within the cap


def test_a_header_that_lies_about_its_payload_is_a_400(orchestrator: TestClient) -> None:
    body = forged([100, 100], payload=lz4.frame.compress(np.zeros(10, np.float32).tobytes()))
    assert typed(orchestrator.put("/v1/frames/f3/depth", content=body, headers=ARRAY)) == (
        400,
        "MALFORMED_ARRAY",
    )


@pytest.mark.parametrize("shape", [[3, 2**31, 2**31], [3, 5000, 5000], [2, 100, 100], [3, 100]], ids=str)
def test_inline_planner_map_headers_are_checked_before_decoding(
    planner: TestClient, shape: list[int]
) -> None:
    part = json.dumps({"pose": POSE, "goal": {"kind": "point", "cells": [[80, 90]]}})
    files = {"request": (None, part), "map": ("map", forged(shape, "|b1"), ARRAY_MEDIA_TYPE)}
    assert typed(planner.post("/v1/plan/inline", files=files)) == (422, "INVALID_MAP")


def test_an_inline_map_bomb_over_the_array_cap_is_a_413(planner: TestClient) -> None:
    part = json.dumps({"pose": POSE, "goal": {"kind": "point", "cells": [[80, 90]]}})
    files = {"request": (None, part), "map": ("map", bomb((3, 1000, 1000), "bool"), ARRAY_MEDIA_TYPE)}
    assert typed(planner.post("/v1/plan/inline", files=files)) == (413, "PAYLOAD_TOO_LARGE")


def test_json_bodies_have_their_own_smaller_limit(planner: TestClient) -> None:
    cells = [[80, 90]] * 10_000  # about 90 kB of JSON, over this app's 50 kB JSON limit
    body = json.dumps({"episode_id": "ep-1", "pose": POSE, "goal": {"kind": "point", "cells": cells}})
    answer = planner.post("/v1/plan", content=body, headers={"content-type": "application/json"})
    assert typed(answer) == (413, "PAYLOAD_TOO_LARGE")


# -- names, ids and write-once frames ------------------------------------------------------------------
def test_a_category_name_has_a_length_limit(mapper: TestClient) -> None:
    detection = {"category": "x" * 5000, "confidence": 0.5, "box_xyxy_px": [0, 0, 4, 4], "source": "me"}
    answer = mapper.post("/v1/episodes/e/detections", json={"frame_key": "f1", "detections": [detection]})
    assert typed(answer) == (422, "VALIDATION_ERROR")
    assert typed(mapper.get("/v1/episodes/e/objects", params={"category": "x" * 65})) == (
        422,
        "VALIDATION_ERROR",
    )


@pytest.mark.parametrize("episode_id", ["a" * 129, "bad id", "../x", ""])
def test_bad_episode_ids_are_422_in_bodies_and_paths(
    planner: TestClient, mapper: TestClient, episode_id: str
) -> None:
    goal = {"kind": "point", "cells": [[80, 90]]}
    answer = planner.post("/v1/plan", json={"episode_id": episode_id, "pose": POSE, "goal": goal})
    assert typed(answer) == (422, "VALIDATION_ERROR")
    if episode_id and "/" not in episode_id:
        assert typed(mapper.get(f"/v1/episodes/{episode_id}/frontiers")) == (422, "VALIDATION_ERROR")


def test_a_frame_channel_is_write_once(orchestrator: TestClient, store: Store) -> None:
    store.put_frame("ep-s0001", {"depth": np.ones((4, 4), np.float32)}, {"episode_id": "ep"})
    fake = encode_array(np.zeros((4, 4), np.float32))
    assert typed(orchestrator.put("/v1/frames/ep-s0001/depth", content=fake, headers=ARRAY)) == (
        409,
        "CONFLICT",
    )
    np.testing.assert_array_equal(store.get_frame("ep-s0001", ["depth"])["depth"], np.ones((4, 4)))
    added = orchestrator.put(
        "/v1/frames/ep-s0001/rgb", content=encode_array(np.zeros((4, 4, 3), np.uint8)), headers=ARRAY
    )
    assert added.status_code == 201 and added.json()["channels"] == {"depth": [4, 4], "rgb": [4, 4, 3]}
