"""The detector app in-process (lifespan runs) with the ground-truth backend and a real Redis."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav.store import Store
from services.detector.app import create_app
from services.detector.settings import DetectorSettings
from tests.service.detector.helpers import CountingBackend, cache_keys, png, put_sim_frame


@pytest.fixture
def client(redis_url: str) -> Iterator[TestClient]:
    settings = DetectorSettings(redis_url=redis_url, backend="ground-truth", max_batch=4)
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def counting(client: TestClient) -> CountingBackend:
    runner = client.app.state.runner  # type: ignore[attr-defined]
    runner.backend = CountingBackend(runner.backend)
    return runner.backend


def test_ready_and_reports_its_backend(client: TestClient) -> None:
    ready = client.get("/readyz")
    assert ready.status_code == 200, ready.text
    assert ready.json()["info"]["backend"] == "ground-truth"
    model = client.get("/v1/model").json()
    assert model["backend"] == "ground-truth" and model["loaded"] is True
    assert model["masks"] is True  # OBJNAV_DETECTOR_MASKS' default


def test_detect_a_stored_frame_returns_the_visible_instances(client: TestClient, store: Store) -> None:
    key = put_sim_frame(store, "f1")
    response = client.post("/v1/detect", json={"frame_key": key})
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["frame_key"] == key and body["model"] == "ground-truth" and body["cached"] is False
    assert (body["image_width_px"], body["image_height_px"]) == (64, 48)
    found = {d["category"]: d for d in body["detections"]}
    assert set(found) == {"bed", "chair"}
    assert found["bed"]["box_xyxy_px"] == [10.0, 5.0, 30.0, 15.0]
    assert found["bed"]["confidence"] == 1.0 and found["bed"]["source"] == "ground-truth"
    assert found["chair"]["instance_id"] == 8


def test_a_frame_is_never_detected_twice(client: TestClient, store: Store) -> None:
    backend = counting(client)
    key = put_sim_frame(store, "f2")
    first = client.post("/v1/detect", json={"frame_key": key}).json()
    by_id = client.post("/v1/detect", json={"frame_key": "f2"}).json()  # same frame, id form
    batch = client.post("/v1/detect/batch", json={"frame_keys": [key, "f2"]}).json()["results"]
    assert backend.frames_detected == 1
    assert by_id["cached"] is True and all(r["cached"] for r in batch)
    assert by_id["detections"] == first["detections"] == batch[0]["detections"]
    assert len(cache_keys(store)) == 1
    ttl = store.redis.ttl(cache_keys(store)[0])
    assert 0 < ttl <= 24 * 3600


def test_concurrent_requests_for_one_frame_detect_it_once(client: TestClient, store: Store) -> None:
    backend = counting(client)
    key = put_sim_frame(store, "f3")
    codes: list[int] = []

    def ask() -> None:
        codes.append(client.post("/v1/detect", json={"frame_key": key}).status_code)

    threads = [threading.Thread(target=ask) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert codes == [200] * 8
    assert backend.frames_detected == 1


def test_batch_detects_only_the_missing_frames_in_one_call(client: TestClient, store: Store) -> None:
    backend = counting(client)
    keys = [put_sim_frame(store, f"b{i}") for i in range(3)]
    client.post("/v1/detect", json={"frame_key": keys[0]})
    results = client.post("/v1/detect/batch", json={"frame_keys": keys}).json()["results"]
    assert [r["frame_key"] for r in results] == keys
    assert [r["cached"] for r in results] == [True, False, False]
    assert backend.frames_detected == 3


def test_unknown_frame_key_is_a_typed_404_and_caches_nothing(client: TestClient, store: Store) -> None:
    response = client.post("/v1/detect", json={"frame_key": "objnav:frame:missing"})
    assert response.status_code == 404
    assert response.json()["error"]["code"] == "KEY_NOT_FOUND"
    assert cache_keys(store) == []


def test_a_bad_key_in_a_batch_fails_it_whole_and_leaves_the_cache_unchanged(
    client: TestClient, store: Store
) -> None:
    good = put_sim_frame(store, "g1")
    response = client.post("/v1/detect/batch", json={"frame_keys": [good, "nope"]})
    assert response.status_code == 404 and response.json()["error"]["code"] == "KEY_NOT_FOUND"
    assert cache_keys(store) == []


def test_too_many_frames_is_a_typed_422(client: TestClient, store: Store) -> None:
    response = client.post("/v1/detect/batch", json={"frame_keys": [f"k{i}" for i in range(5)]})
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "TOO_MANY_FRAMES"


@pytest.mark.parametrize(
    ("kwargs", "status", "code"),
    [
        ({"json": {"frame_keys": []}}, 422, "VALIDATION_ERROR"),
        ({"content": b"{not json", "headers": {"content-type": "application/json"}}, 422, "VALIDATION_ERROR"),
        ({"json": {"frame_keys": ["bad key with spaces"]}}, 422, "VALIDATION_ERROR"),
        ({"content": b"x", "headers": {"content-type": "text/plain"}}, 415, "UNSUPPORTED_MEDIA_TYPE"),
    ],
)
def test_malformed_batch_requests_are_typed_4xx(
    client: TestClient, store: Store, kwargs: dict[str, object], status: int, code: str
) -> None:
    response = client.post("/v1/detect/batch", **kwargs)  # type: ignore[arg-type]
    assert response.status_code == status, response.text
    assert response.json()["error"]["code"] == code
    assert cache_keys(store) == []


@pytest.mark.parametrize(
    ("kwargs", "status", "code"),
    [
        ({"json": {}}, 422, "VALIDATION_ERROR"),
        ({"json": {"frame_key": 5}}, 422, "VALIDATION_ERROR"),
        ({"content": b"[1, 2", "headers": {"content-type": "application/json"}}, 422, "VALIDATION_ERROR"),
        ({"content": b"x", "headers": {"content-type": "application/xml"}}, 415, "UNSUPPORTED_MEDIA_TYPE"),
        ({"content": b""}, 415, "UNSUPPORTED_MEDIA_TYPE"),
    ],
)
def test_malformed_detect_requests_are_typed_4xx(
    client: TestClient, kwargs: dict[str, object], status: int, code: str
) -> None:
    response = client.post("/v1/detect", **kwargs)  # type: ignore[arg-type]
    assert response.status_code == status, response.text
    assert response.json()["error"]["code"] == code


def test_a_frame_without_ground_truth_meta_is_a_typed_422(client: TestClient, store: Store) -> None:
    arrays = {"rgb": np.zeros((4, 4, 3), np.uint8), "semantic": np.zeros((4, 4), np.int32)}
    key = store.put_frame("plain", arrays)
    response = client.post("/v1/detect", json={"frame_key": key})
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "GROUND_TRUTH_UNAVAILABLE"
    assert cache_keys(store) == []


def test_a_frame_without_a_semantic_channel_is_a_typed_404(client: TestClient, store: Store) -> None:
    key = store.put_frame("robot", {"rgb": np.zeros((4, 4, 3), np.uint8)}, {"episode_id": "e"})
    response = client.post("/v1/detect", json={"frame_key": key})
    assert response.status_code == 404 and response.json()["error"]["code"] == "KEY_NOT_FOUND"


def test_an_uploaded_image_cannot_be_ground_truthed(client: TestClient) -> None:
    response = client.post(
        "/v1/detect", content=png(np.zeros((8, 8, 3), np.uint8)), headers={"content-type": "image/png"}
    )
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "GROUND_TRUTH_UNAVAILABLE"
