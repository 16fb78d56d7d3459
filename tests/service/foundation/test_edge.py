"""The shared HTTP edge, through a real app in-process: ops routes, typed errors, limits, frames."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav.encoding import ARRAY_MEDIA_TYPE, decode_array, encode_array
from objnav.testing import free_port
from services.orchestrator.app import create_app
from services.orchestrator.settings import OrchestratorSettings

ARRAY = {"content-type": ARRAY_MEDIA_TYPE}


@pytest.fixture
def client(redis_url: str) -> Iterator[TestClient]:
    settings = OrchestratorSettings(redis_url=redis_url, max_body_bytes=2_000_000)
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def _error(response: object) -> tuple[int, str]:
    body = response.json()  # type: ignore[attr-defined]
    assert set(body["error"]) == {"code", "message", "details"}
    assert body["error"]["message"]
    return response.status_code, body["error"]["code"]  # type: ignore[attr-defined]


def test_health_ready_and_metrics(client: TestClient) -> None:
    assert client.get("/healthz").json()["status"] == "ok"
    ready = client.get("/readyz")
    assert ready.status_code == 200 and ready.json()["ready"] is True
    assert ready.json()["checks"]["redis"] == "ok"
    client.get("/nope")
    metrics = client.get("/metrics").text
    assert (
        'objnav_requests_total{method="GET",route="/healthz",service="orchestrator",status="200"}' in metrics
    )
    assert "objnav_request_duration_seconds_bucket" in metrics


def test_openapi_document_lists_the_routes(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    assert {"/healthz", "/readyz", "/metrics", "/v1/frames/{frame_id}/{channel}"} <= set(paths)


def test_unknown_route_and_wrong_method_are_typed(client: TestClient) -> None:
    assert _error(client.get("/v1/does-not-exist")) == (404, "NOT_FOUND")
    assert _error(client.delete("/healthz")) == (405, "METHOD_NOT_ALLOWED")


def test_readiness_names_redis_when_it_is_unreachable() -> None:
    settings = OrchestratorSettings(redis_url=f"redis://127.0.0.1:{free_port()}/0", redis_timeout_s=0.3)
    with TestClient(create_app(settings)) as test_client:
        ready = test_client.get("/readyz")
        assert ready.status_code == 503
        assert ready.json()["reasons"][0].startswith("redis: Redis unavailable")
        status, code = _error(test_client.get("/v1/frames/f1"))
        assert (status, code) == (503, "STORE_UNAVAILABLE")


def test_frame_channels_round_trip(client: TestClient) -> None:
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    depth = np.random.default_rng(1).random((48, 64), dtype=np.float32)
    put = client.put("/v1/frames/robot-0001/rgb", content=encode_array(rgb), headers=ARRAY)
    assert put.status_code == 201 and put.json()["frame_key"] == "objnav:frame:robot-0001"
    client.put("/v1/frames/robot-0001/depth", content=encode_array(depth), headers=ARRAY)
    info = client.get("/v1/frames/robot-0001").json()
    assert info["channels"] == {"rgb": [48, 64, 3], "depth": [48, 64]}
    got = client.get("/v1/frames/robot-0001/depth")
    assert got.headers["content-type"] == ARRAY_MEDIA_TYPE
    np.testing.assert_array_equal(decode_array(got.content), depth)


@pytest.mark.parametrize(
    ("body", "headers", "expected"),
    [
        (encode_array(np.zeros((8, 8), np.float64)), ARRAY, (422, "ARRAY_SPEC_MISMATCH")),  # wrong dtype
        (encode_array(np.zeros((8, 8, 2), np.float32)), ARRAY, (422, "ARRAY_SPEC_MISMATCH")),  # wrong ndim
        (encode_array(np.zeros((8, 8), np.float32))[:-3], ARRAY, (400, "MALFORMED_ARRAY")),  # truncated
        (b"\x89PNG not an array", ARRAY, (400, "MALFORMED_ARRAY")),
        (
            encode_array(np.zeros((8, 8), np.float32)),
            {"content-type": "application/json"},
            (415, "UNSUPPORTED_MEDIA_TYPE"),
        ),
        (encode_array(np.zeros((8, 8), np.float32)), {}, (415, "UNSUPPORTED_MEDIA_TYPE")),
    ],
)
def test_bad_array_bodies_are_typed_4xx_and_store_nothing(
    client: TestClient, body: bytes, headers: dict[str, str], expected: tuple[int, str]
) -> None:
    assert _error(client.put("/v1/frames/f9/depth", content=body, headers=headers)) == expected
    assert _error(client.get("/v1/frames/f9")) == (404, "KEY_NOT_FOUND")


def test_mismatched_channel_sizes_are_refused_and_keep_the_frame(client: TestClient) -> None:
    client.put("/v1/frames/f3/rgb", content=encode_array(np.zeros((10, 10, 3), np.uint8)), headers=ARRAY)
    bad = client.put(
        "/v1/frames/f3/depth", content=encode_array(np.zeros((12, 10), np.float32)), headers=ARRAY
    )
    assert _error(bad) == (422, "ARRAY_SPEC_MISMATCH")
    assert client.get("/v1/frames/f3").json()["channels"] == {"rgb": [10, 10, 3]}


def test_unknown_channel_and_bad_ids_are_validation_errors(client: TestClient) -> None:
    body = encode_array(np.zeros((4, 4), np.float32))
    assert _error(client.put("/v1/frames/f1/thermal", content=body, headers=ARRAY))[0] == 422
    assert _error(client.put("/v1/frames/bad%20id/depth", content=body, headers=ARRAY)) == (
        422,
        "VALIDATION_ERROR",
    )


def test_oversized_bodies_are_refused_declared_or_chunked(client: TestClient) -> None:
    big = encode_array(np.random.default_rng(0).random((1200, 1200), dtype=np.float32))
    assert len(big) > 2_000_000
    assert _error(client.put("/v1/frames/f4/depth", content=big, headers=ARRAY)) == (413, "PAYLOAD_TOO_LARGE")

    def chunks() -> Iterator[bytes]:
        for start in range(0, len(big), 65536):
            yield big[start : start + 65536]

    chunked = client.put("/v1/frames/f4/depth", content=chunks(), headers=ARRAY)
    assert _error(chunked) == (413, "PAYLOAD_TOO_LARGE")
