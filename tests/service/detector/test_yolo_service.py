"""The detector app with the YOLO backend on weights the tests train themselves."""

from __future__ import annotations

import io
import logging
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from objnav.clients.detector import DetectorClient
from objnav.errors import ObjnavError
from objnav.store import Store
from services.detector.app import create_app
from services.detector.local import LocalDetectorClient
from services.detector.settings import DetectorSettings
from tests.service.detector.helpers import CountingBackend, cache_keys, png
from tests.unit.detector.synthetic import SIDE_PX, draw, draw_disc

pytestmark = pytest.mark.slow


def settings_for(redis_url: str, weights: Path, **extra: object) -> DetectorSettings:
    return DetectorSettings(
        redis_url=redis_url,
        weights=weights,
        image_size_px=SIDE_PX,
        confidence_threshold=0.25,
        device="cpu",
        max_image_pixels=200_000,
        **extra,  # type: ignore[arg-type]
    )


@pytest.fixture
def settings(redis_url: str, tiny_weights: Path) -> DetectorSettings:
    return settings_for(redis_url, tiny_weights)


@pytest.fixture
def client(settings: DetectorSettings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def jpeg(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(array).save(buf, format="JPEG", quality=95)
    return buf.getvalue()


def post_image(client: TestClient, data: bytes, media_type: str = "image/png") -> httpx.Response:
    return client.post("/v1/detect", content=data, headers={"content-type": media_type})


def test_ready_with_weights_and_class_mapping(client: TestClient, tiny_weights: Path) -> None:
    ready = client.get("/readyz")
    assert ready.status_code == 200, ready.text
    model = client.get("/v1/model").json()
    assert model["loaded"] and model["weights_path"] == str(tiny_weights)
    assert model["classes"] == {"chair": "chair", "sofa": "couch"}
    assert model["device"] == "cpu" and model["image_size_px"] == SIDE_PX
    assert model["masks"] is False  # a box model: no masks, whatever OBJNAV_DETECTOR_MASKS says


def test_stored_frame_is_detected_once_and_then_served_from_redis(
    client: TestClient, store: Store, tiny_weights: Path
) -> None:
    runner = client.app.state.runner  # type: ignore[attr-defined]
    runner.backend = backend = CountingBackend(runner.backend)
    rgb, cls, _ = draw(3, 5000)
    key = store.put_frame("y1", {"rgb": rgb}, {"episode_id": "e"})
    first = client.post("/v1/detect", json={"frame_key": key}).json()
    second = client.post("/v1/detect", json={"frame_key": key}).json()
    assert backend.frames_detected == 1
    assert first["cached"] is False and second["cached"] is True
    assert first["detections"] == second["detections"]
    assert first["model"] == f"yolo:{tiny_weights.name}"
    assert first["detections"] and first["detections"][0]["category"] == ("chair", "couch")[cls]


@pytest.mark.parametrize(
    ("encode", "media_type", "note"),
    [
        (lambda a: png(a), "image/png", None),
        (jpeg, "image/jpeg", None),
        (lambda a: png(a, "RGBA"), "image/png", "RGBA"),
        (lambda a: png(a, "L"), "image/png", "converted L"),
    ],
)
def test_uploaded_images_are_detected_and_conversions_noted(
    client: TestClient, store: Store, encode: object, media_type: str, note: str | None
) -> None:
    rgb, _, _ = draw(1, 5000)
    response = post_image(client, encode(rgb), media_type)  # type: ignore[operator]
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["frame_key"] is None and (body["image_width_px"], body["image_height_px"]) == (64, 64)
    if note is None:
        assert body["notes"] == []
    else:
        assert any(note in n for n in body["notes"]), body["notes"]
    assert cache_keys(store) == []  # uploads have no key to cache under


@pytest.mark.parametrize(
    ("data", "media_type", "status", "code"),
    [
        (b"definitely not an image", "image/png", 415, "NOT_AN_IMAGE"),
        (png(np.zeros((16, 16, 3), np.uint8))[:40], "image/png", 422, "CORRUPT_IMAGE"),
        (
            jpeg(np.random.default_rng(1).integers(0, 255, (64, 64, 3), dtype=np.uint8))[:300],
            "image/jpeg",
            422,
            "CORRUPT_IMAGE",
        ),
        (b"", "image/png", 422, "EMPTY_IMAGE"),
        (png(np.zeros((500, 500), np.uint8)), "image/png", 413, "IMAGE_TOO_LARGE"),
        (png(np.zeros((8, 8, 3), np.uint8)), "image/gif", 415, "UNSUPPORTED_MEDIA_TYPE"),
    ],
)
def test_bad_images_are_typed_4xx_and_change_nothing(
    client: TestClient, store: Store, data: bytes, media_type: str, status: int, code: str
) -> None:
    before = sorted(store.redis.keys("*"))
    response = post_image(client, data, media_type)
    assert response.status_code == status, response.text
    assert response.json()["error"]["code"] == code
    assert response.json()["error"]["message"]
    assert sorted(store.redis.keys("*")) == before


def test_oversized_stored_frame_is_refused(client: TestClient, store: Store) -> None:
    key = store.put_frame("big", {"rgb": np.zeros((500, 500, 3), np.uint8)})
    response = client.post("/v1/detect", json={"frame_key": key})
    assert response.status_code == 413 and response.json()["error"]["code"] == "IMAGE_TOO_LARGE"
    assert cache_keys(store) == []


def test_http_client_and_in_process_client_give_the_same_answers(
    client: TestClient, settings: DetectorSettings, store: Store
) -> None:
    keys = [store.put_frame(f"c{i}", {"rgb": draw(i, 5000)[0]}) for i in range(3)]
    http = DetectorClient(client)  # TestClient is an httpx.Client
    local = LocalDetectorClient.from_settings(settings, store)
    assert http.detect(keys[0]).detections == local.detect(keys[0]).detections
    remote_batch, local_batch = http.detect_batch(keys), local.detect_batch(keys)
    assert [r.detections for r in remote_batch] == [r.detections for r in local_batch]
    image = png(draw(2, 5000)[0])
    assert http.detect_image(image).detections == local.detect_image(image).detections
    with pytest.raises(ObjnavError) as info:
        http.detect("objnav:frame:none")
    assert info.value.code == "KEY_NOT_FOUND"
    with pytest.raises(ObjnavError) as info:
        local.detect("objnav:frame:none")
    assert info.value.code == "KEY_NOT_FOUND"


def test_missing_weights_leave_the_service_up_and_say_what_to_do(
    redis_url: str, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    missing = tmp_path / "no-such-weights.onnx"
    app = create_app(settings_for(redis_url, missing))
    with caplog.at_level(logging.ERROR, logger="objnav.detector"), TestClient(app) as client:
        assert client.get("/healthz").status_code == 200
        ready = client.get("/readyz")
        assert ready.status_code == 503
        assert any(str(missing) in reason for reason in ready.json()["reasons"])
        response = client.post("/v1/detect", json={"frame_key": "anything"})
        assert response.status_code == 503
        assert response.json()["error"]["code"] == "MODEL_NOT_LOADED"
        assert str(missing) in response.json()["error"]["message"]
    logged = "\n".join(r.getMessage() for r in caplog.records)
    assert str(missing) in logged and "OBJNAV_DETECTOR_WEIGHTS" in logged


def test_unreadable_weights_are_not_ready(redis_url: str, tmp_path: Path) -> None:
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"\x00" * 100)
    with TestClient(create_app(settings_for(redis_url, broken))) as client:
        ready = client.get("/readyz")
        assert ready.status_code == 503 and str(broken) in " ".join(ready.json()["reasons"])


def test_segmentation_weights_send_masks_and_say_so(redis_url: str, tiny_segment_weights: Path) -> None:
    with TestClient(create_app(settings_for(redis_url, tiny_segment_weights))) as client:
        model = client.get("/v1/model").json()
        assert model["loaded"] and model["task"] == "segment" and model["masks"] is True
        response = post_image(client, png(draw_disc(0, 5000)[0]))
        assert response.status_code == 200, response.text
        detections = response.json()["detections"]
        assert detections and all(d["mask"]["size_hw_px"] == [SIDE_PX, SIDE_PX] for d in detections)
        assert all(sum(d["mask"]["counts"]) == SIDE_PX * SIDE_PX for d in detections)


def test_weights_of_another_task_than_configured_are_not_ready(
    redis_url: str, tiny_segment_weights: Path
) -> None:
    app = create_app(settings_for(redis_url, tiny_segment_weights, task="detect"))
    with TestClient(app) as client:
        ready = client.get("/readyz")
        assert ready.status_code == 503
        reasons = " ".join(ready.json()["reasons"])
        assert tiny_segment_weights.name in reasons and "task detect" in reasons
        response = post_image(client, png(draw_disc(0, 5000)[0]))
        assert response.status_code == 503 and response.json()["error"]["code"] == "MODEL_NOT_LOADED"
