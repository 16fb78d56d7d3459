"""Bad input gets a typed 4xx and leaves the stored map, observations and objects unchanged."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.contracts.common import Camera, Pose
from objnav.layout_map import MAP_PART
from objnav.masks import rle_from_bool
from objnav.store import Store
from objnav.testing import RedisServer
from tests.service.mapper.conftest import PutFrame
from tests.unit.mapper.scenes import wall_depth

CAMERA = Camera()
EAST = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)


def snapshot(store: Store, episode: str = "ep1") -> tuple[object, ...]:
    current = store.get_versioned(keys.episode(episode, MAP_PART))
    observations = store.redis.lrange(keys.episode(episode, "observations"), 0, -1)
    objects = store.get_versioned(keys.episode(episode, "objects"))
    return current.version, current.fields, observations, objects.version, objects.fields


@pytest.fixture
def started(
    client: TestClient, put_frame: PutFrame, store: Store
) -> Iterator[Callable[[], tuple[object, ...]]]:
    """An episode with one observation; yields a function that says whether state changed."""
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    assert (
        client.post(
            "/v1/episodes/ep1/observations", json={"frame_key": key, "pose": EAST.model_dump()}
        ).status_code
        == 200
    )
    before = snapshot(store)
    yield lambda: before
    assert snapshot(store) == before, "a rejected request changed the stored state"


def post_obs(client: TestClient, **body: object) -> tuple[int, dict]:
    response = client.post("/v1/episodes/ep1/observations", json=body)
    return response.status_code, response.json()


def test_unknown_frame(client: TestClient, started: object) -> None:
    status, body = post_obs(client, frame_key="never-stored", pose=EAST.model_dump())
    assert status == 404 and body["error"]["code"] == "KEY_NOT_FOUND"


def test_expired_frame(client: TestClient, started: object, put_frame: PutFrame, store: Store) -> None:
    key = put_frame("gone", wall_depth(CAMERA, 2.0), EAST)
    store.delete(key)  # what expiry does
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    assert status == 404 and body["error"]["code"] == "KEY_NOT_FOUND"


def test_frame_without_depth(client: TestClient, started: object, store: Store) -> None:
    key = store.put_frame(
        "rgb-only", {"rgb": np.zeros((480, 640, 3), np.uint8)}, {"camera": CAMERA.model_dump()}
    )
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    assert status == 404 and body["error"]["code"] == "KEY_NOT_FOUND" and "depth" in body["error"]["message"]


def test_depth_of_the_wrong_dtype(client: TestClient, started: object, put_frame: PutFrame) -> None:
    key = put_frame("f64", np.ones((480, 640), np.float64), EAST)
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    assert status == 422 and body["error"]["code"] == "ARRAY_SPEC_MISMATCH"


def test_depth_of_the_wrong_shape_for_its_camera(
    client: TestClient, started: object, put_frame: PutFrame
) -> None:
    key = put_frame("small", np.ones((240, 320), np.float32), EAST)
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    assert status == 422 and body["error"]["code"] == "BAD_DEPTH"
    assert body["error"]["details"]["camera_shape"] == [480, 640]


def test_nan_and_inf_depth_are_counted_not_fatal(client: TestClient, put_frame: PutFrame) -> None:
    depth = wall_depth(CAMERA, 2.0)
    depth[:20] = np.nan
    depth[20:30] = np.inf
    key = put_frame("nan", depth, EAST)
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    assert status == 200 and body["invalid_depth_px"] == 30 * 640


def test_pose_jump_is_rejected_unless_teleport(client: TestClient, put_frame: PutFrame, store: Store) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    assert post_obs(client, frame_key=key, pose=EAST.model_dump())[0] == 200
    before = snapshot(store)
    far = Pose(x_m=4.0, y_m=0.0, heading_rad=0.0)
    far_key = put_frame("f1", wall_depth(CAMERA, 2.0), far)
    status, body = post_obs(client, frame_key=far_key, pose=far.model_dump())
    assert (
        status == 422 and body["error"]["code"] == "POSE_JUMP" and body["error"]["details"]["jump_m"] == 4.0
    )
    assert snapshot(store) == before
    status, body = post_obs(client, frame_key=far_key, pose=far.model_dump(), teleport=True)
    assert status == 200 and body["observation_index"] == 1


def test_pose_off_the_map(client: TestClient, started: object, put_frame: PutFrame) -> None:
    pose = Pose(x_m=0.5, y_m=0.0, heading_rad=0.0)
    key = put_frame("f1", wall_depth(CAMERA, 2.0), pose)
    status, body = post_obs(
        client, frame_key=key, pose={"x_m": 30.0, "y_m": 0.0, "heading_rad": 0.0}, teleport=True
    )
    assert status == 422 and body["error"]["code"] == "POSE_OFF_MAP"


def test_frame_without_camera_needs_one_in_the_request(client: TestClient, put_frame: PutFrame) -> None:
    key = put_frame("nocam", wall_depth(CAMERA, 2.0), EAST, camera=None)
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    assert status == 422 and body["error"]["code"] == "NO_CAMERA"
    status, body = post_obs(client, frame_key=key, pose=EAST.model_dump(), camera=CAMERA.model_dump())
    assert status == 200


@pytest.mark.parametrize(
    "body",
    [
        {"frame_key": "f0"},
        {"frame_key": "f0", "pose": {"x_m": "north", "y_m": 0, "heading_rad": 0}},
        {"frame_key": "f0", "pose": {"x_m": 0, "y_m": 0, "heading_rad": 0, "tilt_rad": 4.0}},
        {"frame_key": "bad key!", "pose": {"x_m": 0, "y_m": 0, "heading_rad": 0}},
    ],
    ids=["no-pose", "pose-not-a-number", "tilt-out-of-range", "invalid-frame-key"],
)
def test_malformed_requests(client: TestClient, started: object, body: dict) -> None:
    response = client.post("/v1/episodes/ep1/observations", json=body)
    assert response.status_code == 422 and response.json()["error"]["code"] == "VALIDATION_ERROR"


def test_nan_pose_is_rejected(client: TestClient, started: object) -> None:
    response = client.post(
        "/v1/episodes/ep1/observations",
        content=b'{"frame_key": "f0", "pose": {"x_m": NaN, "y_m": 0, "heading_rad": 0}}',
        headers={"content-type": "application/json"},
    )
    assert response.status_code == 422


def test_not_json(client: TestClient, started: object) -> None:
    response = client.post(
        "/v1/episodes/ep1/observations", content=b"x", headers={"content-type": "text/plain"}
    )
    assert response.status_code == 415 and response.json()["error"]["code"] == "UNSUPPORTED_MEDIA_TYPE"


def test_invalid_episode_id(client: TestClient) -> None:
    response = client.get("/v1/episodes/bad%20id/frontiers")
    assert response.status_code == 422 and response.json()["error"]["code"] == "VALIDATION_ERROR"


def test_detections_with_a_bad_box(client: TestClient, started: object) -> None:
    det = {"category": "bed", "confidence": 0.9, "box_xyxy_px": [700, 10, 800, 50], "source": "test"}
    response = client.post("/v1/episodes/ep1/detections", json={"frame_key": "f0", "detections": [det]})
    assert response.status_code == 422 and response.json()["error"]["code"] == "BAD_DETECTION"


GOOD_BOX = [300, 100, 340, 200]
FRAME_PX = CAMERA.height_px * CAMERA.width_px


@pytest.mark.parametrize(
    ("mask", "code"),
    [
        ({"size_hw_px": [240, 320], "counts": [1000, 10, 240 * 320 - 1010]}, "MASK_SIZE_MISMATCH"),
        ({"size_hw_px": [480, 640], "counts": [1000, 10, 5]}, "MASK_COUNTS_MISMATCH"),
        ({"size_hw_px": [480, 640], "counts": [FRAME_PX - 5, 10]}, "MASK_COUNTS_MISMATCH"),
        ({"size_hw_px": [480, 640], "counts": [FRAME_PX]}, "MASK_EMPTY"),
        ({"size_hw_px": [480, 640], "counts": [1000, 0, FRAME_PX - 1000]}, "MASK_EMPTY"),
    ],
    ids=["other-size", "short-counts", "long-counts", "no-foreground", "zero-runs"],
)
def test_detections_with_a_bad_mask(client: TestClient, started: object, mask: dict, code: str) -> None:
    good = {"category": "bed", "confidence": 0.9, "box_xyxy_px": GOOD_BOX, "source": "test"}
    bad = {**good, "mask": mask}
    body = {"frame_key": "f0", "detections": [good, bad]}
    response = client.post("/v1/episodes/ep1/detections", json=body)
    error = response.json()["error"]
    assert response.status_code == 422 and error["code"] == code
    assert error["details"]["index"] == 1 and "detection 1 (bed)" in error["message"]


@pytest.mark.parametrize(
    "mask",
    [
        {"size_hw_px": [480, 640], "counts": [-1, 10]},
        {"size_hw_px": [0, 640], "counts": [0]},
        {"size_hw_px": [480, 640], "counts": []},
        {"size_hw_px": [480, 640], "counts": "AAAA"},
    ],
    ids=["negative-run", "zero-height", "no-counts", "compressed-string"],
)
def test_detections_with_a_malformed_mask(client: TestClient, started: object, mask: dict) -> None:
    det = {"category": "bed", "confidence": 0.9, "box_xyxy_px": GOOD_BOX, "source": "test", "mask": mask}
    response = client.post("/v1/episodes/ep1/detections", json={"frame_key": "f0", "detections": [det]})
    assert response.status_code == 422 and response.json()["error"]["code"] == "VALIDATION_ERROR"


def test_detections_with_a_good_mask_and_without_one(client: TestClient, put_frame: PutFrame) -> None:
    """Old clients (boxes only) and new ones (a mask) both localise the wall 2 m east."""
    key = put_frame("fm", wall_depth(CAMERA, 2.0), EAST)
    assert post_obs(client, frame_key=key, pose=EAST.model_dump())[0] == 200
    rows, cols = np.mgrid[0:480, 0:640]
    inside = (rows >= 100) & (rows < 200) & (cols >= 300) & (cols < 340)
    box_only = {"category": "bed", "confidence": 0.9, "box_xyxy_px": GOOD_BOX, "source": "test"}
    masked = {**box_only, "category": "tv", "mask": rle_from_bool(inside).model_dump(mode="json")}
    body = {"frame_key": key, "detections": [box_only, masked]}
    response = client.post("/v1/episodes/ep1/detections", json=body)
    assert response.status_code == 200, response.text
    assert response.json()["cells_added"]["bed"] > 0 and response.json()["cells_added"]["tv"] > 0
    objects = client.get("/v1/episodes/ep1/objects").json()["instances"]
    for category in ("bed", "tv"):
        assert abs(objects[category][0]["x_m"] - 2.0) < 0.15


def test_detections_for_an_unknown_episode(client: TestClient, put_frame: PutFrame) -> None:
    key = put_frame("f9", wall_depth(CAMERA, 2.0), EAST)
    response = client.post("/v1/episodes/other/detections", json={"frame_key": key, "detections": []})
    assert response.status_code == 404 and response.json()["error"]["code"] == "EPISODE_NOT_FOUND"


def test_detections_for_a_frame_with_no_pose(
    client: TestClient, started: object, put_frame: PutFrame
) -> None:
    key = put_frame("nopose", wall_depth(CAMERA, 2.0), None)
    det = {"category": "bed", "confidence": 0.9, "box_xyxy_px": [300, 100, 340, 200], "source": "test"}
    response = client.post("/v1/episodes/ep1/detections", json={"frame_key": key, "detections": [det]})
    assert response.status_code == 409 and response.json()["error"]["code"] == "FRAME_NOT_INTEGRATED"


def test_redis_down_is_a_503_not_a_hang(
    client: TestClient, put_frame: PutFrame, redis_server: RedisServer
) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    assert post_obs(client, frame_key=key, pose=EAST.model_dump())[0] == 200
    redis_server.kill()
    try:
        frontiers = client.get("/v1/episodes/ep1/frontiers")
        status, body = post_obs(client, frame_key=key, pose=EAST.model_dump())
    finally:
        redis_server.start()
    assert frontiers.status_code == 503 and frontiers.json()["error"]["code"] == "STORE_UNAVAILABLE"
    assert status == 503 and body["error"]["code"] == "STORE_UNAVAILABLE"


def test_detections_on_another_episodes_frame_need_a_pose(
    client: TestClient, started: object, put_frame: PutFrame
) -> None:
    key = put_frame("elsewhere", wall_depth(CAMERA, 2.0), EAST, episode_id="other-episode")
    det = {"category": "bed", "confidence": 0.9, "box_xyxy_px": [300, 100, 340, 200], "source": "test"}
    response = client.post("/v1/episodes/ep1/detections", json={"frame_key": key, "detections": [det]})
    assert response.status_code == 409 and response.json()["error"]["code"] == "FRAME_NOT_INTEGRATED"
