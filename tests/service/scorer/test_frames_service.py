"""POST /v1/score/frontiers and /v1/score/frames: detections from the detector, then scores.

Frame keys go to the real detector app (in-process, ground-truth backend reading the
stored semantic masks). Uploaded images need a trained detector, which does not ship
here: those tests use FakeDetectorTransport (conftest) for the detector only.
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav.store import Store
from objnav.testing import free_port
from services.detector.app import create_app as create_detector_app
from services.detector.settings import DetectorSettings
from services.scorer.app import create_app
from services.scorer.settings import ScorerSettings
from tests.service.scorer.conftest import FakeDetectorTransport

PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 64
CATEGORIES = {"1": "bed", "2": "chair", "3": "toilet", "4": "tv"}


def put_frame(store: Store, frame_id: str, instances: list[int]) -> str:
    semantic = np.zeros((48, 64), np.int32)
    for i, instance in enumerate(instances):
        semantic[5 + 10 * i : 12 + 10 * i, 5:40] = instance
    return store.put_frame(
        frame_id,
        {"rgb": np.full((48, 64, 3), 90, np.uint8), "semantic": semantic},
        {"episode_id": "ep", "step": 0, "instance_categories": CATEGORIES},
    )


@pytest.fixture
def with_real_detector(redis_url: str, scorer_settings: ScorerSettings) -> Iterator[TestClient]:
    detector_settings = DetectorSettings(redis_url=redis_url, backend="ground-truth")
    with (
        TestClient(create_detector_app(detector_settings), base_url="http://detector") as detector,
        TestClient(create_app(scorer_settings, detector_http=detector)) as scorer,
    ):
        yield scorer


def test_frontiers_are_described_from_the_detector(with_real_detector: TestClient, store: Store) -> None:
    bedroom = [put_frame(store, "ep-1", [1, 2]), put_frame(store, "ep-2", [1])]
    bathroom = [put_frame(store, "ep-3", [3])]
    response = with_real_detector.post(
        "/v1/score/frontiers",
        json={
            "goal": "bed",
            "frontiers": [
                {"id": "north", "frame_keys": bedroom},
                {"id": "east", "frame_keys": ["ep-3"]},  # an id works as well as a key
                {"id": "blind", "frame_keys": []},
            ],
        },
    )
    assert response.status_code == 200, response.text
    north, east, blind = response.json()["frontiers"]
    assert north["description"]["per_frame"] == [["bed", "chair"], ["bed"]]
    assert north["description"]["objects"][0]["name"] == "bed"
    assert north["description"]["objects"][0]["frames"] == 2
    assert north["sentences"][0] == "A room containing bed, chair, and chair."
    assert east["description"]["context"] == "A room containing toilet and"
    assert blind["empty"] is True and blind["goal_probability"] == pytest.approx(1 / 6)
    assert bathroom[0].endswith("ep-3")


def test_unknown_frame_key_is_the_detectors_404(with_real_detector: TestClient) -> None:
    response = with_real_detector.post(
        "/v1/score/frontiers", json={"goal": "bed", "frontiers": [{"id": "a", "frame_keys": ["nope-1"]}]}
    )
    assert response.status_code == 404, response.text
    assert response.json()["error"]["code"] == "KEY_NOT_FOUND"


def test_frame_keys_in_groups_use_the_real_detector(with_real_detector: TestClient, store: Store) -> None:
    put_frame(store, "ep-7", [4])
    response = with_real_detector.post(
        "/v1/score/frames", files=[("goal", (None, "tv")), ("living", (None, "ep-7"))]
    )
    assert response.status_code == 200, response.text
    group = response.json()["groups"][0]
    assert group["group"] == "living"
    assert [d["category"] for d in group["frames"][0]["detections"]] == ["tv"]
    assert response.json()["detector_model"] == "ground-truth"


def test_uploaded_groups_are_detected_described_and_scored(
    client: TestClient, fake_detector: FakeDetectorTransport
) -> None:
    response = client.post(
        "/v1/score/frames",
        data={"goal": "tv", "labels": "tv, bed, toilet"},
        files=[
            ("living", ("a.png", PNG, "image/png")),
            ("living", ("b.png", PNG, "image/png")),
            ("bath", ("c.png", PNG, "image/png")),
        ],
    )
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["labels"] == ["tv", "bed", "toilet"] and body["detector_model"] == "fake-detector"
    assert [g["group"] for g in body["groups"]] == ["living", "bath"]
    living = body["groups"][0]
    assert [f["name"] for f in living["frames"]] == ["a.png", "b.png"]
    assert living["score"]["description"]["objects"][0] == {
        "name": "couch",
        "frames": 2,
        "detections": 2,
        "max_confidence": 0.95,
    }
    assert sum(living["score"]["distribution"].values()) == pytest.approx(1.0)
    assert fake_detector.calls == ["/v1/detect"] * 3


def test_detector_down_is_503_with_the_reason(
    client: TestClient, fake_detector: FakeDetectorTransport
) -> None:
    fake_detector.down = True
    response = client.post(
        "/v1/score/frontiers", json={"goal": "bed", "frontiers": [{"id": "a", "frame_keys": ["ep1-1"]}]}
    )
    assert response.status_code == 503
    error = response.json()["error"]
    assert error["code"] == "UPSTREAM_UNAVAILABLE" and "detector" in error["message"]


def test_detector_that_never_answers_times_out(scorer_settings: ScorerSettings) -> None:
    port = free_port()
    with socket.socket() as silent:  # accepts connections (backlog) but never replies
        silent.bind(("127.0.0.1", port))
        silent.listen(8)
        settings = scorer_settings.model_copy(
            update={"detector_url": f"http://127.0.0.1:{port}", "detector_timeout_s": 0.3}
        )
        with TestClient(create_app(settings)) as client:
            response = client.post(
                "/v1/score/frontiers",
                json={"goal": "bed", "frontiers": [{"id": "a", "frame_keys": ["ep1-1"]}]},
            )
    assert response.status_code == 503
    assert "timed out" in response.json()["error"]["message"]  # the setting's timeout, not a hang


def test_detector_refusing_connections_is_503(scorer_settings: ScorerSettings) -> None:
    settings = scorer_settings.model_copy(update={"detector_url": f"http://127.0.0.1:{free_port()}"})
    with TestClient(create_app(settings)) as client:
        response = client.post(
            "/v1/score/frames", data={"goal": "bed"}, files=[("g", ("a.png", PNG, "image/png"))]
        )
    assert response.status_code == 503
    assert response.json()["error"]["code"] == "UPSTREAM_UNAVAILABLE"


def test_background_loading_becomes_ready(scorer_settings: ScorerSettings) -> None:
    settings = scorer_settings.model_copy(update={"load_in_background": True})
    http = httpx.Client(transport=FakeDetectorTransport(), base_url="http://detector")
    with TestClient(create_app(settings, detector_http=http)) as client:
        client.app.state.models.wait(30)  # type: ignore[attr-defined]
        assert client.get("/readyz").status_code == 200


def test_many_frames_go_to_the_detector_in_batches(
    make_client: Callable[[ScorerSettings], TestClient],
    scorer_settings: ScorerSettings,
    fake_detector: FakeDetectorTransport,
) -> None:
    client = make_client(scorer_settings.model_copy(update={"detector_batch_size": 2}))
    frontiers = [
        {"id": "a", "frame_keys": ["ep1-1", "ep1-2", "ep1-3"]},
        {"id": "b", "frame_keys": ["ep1-3", "ep1-4", "objnav:frame:ep1-1"]},  # repeats are asked once
    ]
    response = client.post("/v1/score/frontiers", json={"goal": "bed", "frontiers": frontiers})
    assert response.status_code == 200, response.text
    assert fake_detector.calls == ["/v1/detect/batch"] * 2  # 4 distinct keys, 2 per call
    b = response.json()["frontiers"][1]
    assert b["description"]["per_frame"] == [["sink", "toilet"], [], ["bed", "lamp"]]
