"""Scorer app fixtures: a tiny random GPT-2 as the language model and a fake detector transport.

``FakeDetectorTransport`` stands in for the detector service only where the real
one cannot run here (no COCO weights ship offline); it answers the detector's
contract (objnav.contracts.detector) from a table of canned detections.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from services.scorer.app import create_app
from services.scorer.settings import ScorerSettings
from tests.unit.scorer.tiny_lm import build_tiny_gpt2


@pytest.fixture(scope="session")
def tiny_gpt2_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tiny_gpt2(tmp_path_factory.mktemp("tiny-gpt2"))


def _det(category: str, confidence: float = 0.95) -> dict[str, object]:
    return {"category": category, "confidence": confidence, "box_xyxy_px": [1, 2, 30, 40], "source": "fake"}


FRAME_OBJECTS: dict[str, list[str]] = {
    "objnav:frame:ep1-1": ["bed", "lamp"],
    "objnav:frame:ep1-2": ["nightstand", "bed"],
    "objnav:frame:ep1-3": ["sink", "toilet"],
    "objnav:frame:ep1-4": [],
}
"""Canned detections per frame key; uploaded images get IMAGE_OBJECTS."""
IMAGE_OBJECTS = ["couch", "tv"]


class FakeDetectorTransport(httpx.BaseTransport):
    """Fake of the detector's HTTP API (POST /v1/detect, /v1/detect/batch); records its calls."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.down = False

    def _result(self, key: str | None, objects: list[str]) -> dict[str, object]:
        return {
            "frame_key": key,
            "model": "fake-detector",
            "detections": [_det(o) for o in objects],
            "image_width_px": 64,
            "image_height_px": 48,
            "cached": False,
            "notes": [],
        }

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        self.calls.append(request.url.path)
        if self.down:
            raise httpx.ConnectError("connection refused", request=request)
        if request.url.path == "/v1/detect/batch":
            keys = json.loads(request.content)["frame_keys"]
            missing = [k for k in keys if k not in FRAME_OBJECTS]
            if missing:
                body = {
                    "error": {
                        "code": "KEY_NOT_FOUND",
                        "message": f"frame {missing[0]!r} not found",
                        "details": {},
                    }
                }
                return httpx.Response(404, json=body)
            return httpx.Response(200, json={"results": [self._result(k, FRAME_OBJECTS[k]) for k in keys]})
        if request.url.path == "/v1/detect":
            return httpx.Response(200, json=self._result(None, IMAGE_OBJECTS))
        return httpx.Response(
            404, json={"error": {"code": "NOT_FOUND", "message": "no route", "details": {}}}
        )


@pytest.fixture
def fake_detector() -> FakeDetectorTransport:
    return FakeDetectorTransport()


@pytest.fixture
def scorer_settings(redis_url: str, tiny_gpt2_dir: Path, tmp_path: Path) -> ScorerSettings:
    return ScorerSettings(
        redis_url=redis_url,
        model=str(tiny_gpt2_dir),
        model_cache_dir=tmp_path / "models",
        embedding_model="",
        dtype="float32",  # the same numbers on every machine (auto picks bfloat16 where native)
        # the app's behaviour, not a runtime: torch needs no per-test export (the onnx runtime's
        # scores are checked against it in tests/unit/scorer/test_onnx_runtime.py)
        runtime="torch",
        load_in_background=False,
        max_frontiers=4,
        max_labels=8,
        max_files=3,
        max_file_bytes=4096,
        max_frames_per_frontier=4,
        max_objects_per_frontier=16,
    )


@pytest.fixture
def make_client(
    fake_detector: FakeDetectorTransport,
) -> Iterator[Callable[[ScorerSettings], TestClient]]:
    opened: list[TestClient] = []

    def make(settings: ScorerSettings) -> TestClient:
        http = httpx.Client(transport=fake_detector, base_url="http://detector")
        client = TestClient(create_app(settings, detector_http=http))
        client.__enter__()
        opened.append(client)
        return client

    yield make
    for client in opened:
        client.__exit__(None, None, None)


@pytest.fixture
def client(
    make_client: Callable[[ScorerSettings], TestClient], scorer_settings: ScorerSettings
) -> TestClient:
    return make_client(scorer_settings)
