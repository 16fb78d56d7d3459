"""The detector as a real uvicorn process with a real redis-server."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from objnav.clients.detector import DetectorClient
from objnav.errors import ObjnavError
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until

pytestmark = pytest.mark.integration
READY_TIMEOUT_S = 120.0


@pytest.fixture(scope="module")
def redis() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


@pytest.fixture
def store(redis: RedisServer) -> Iterator[Store]:
    client = connect(redis.url)
    client.flushdb()
    yield Store(client, ttl_s=600)
    client.close()


def start(redis: RedisServer, log_dir: Path, **env: str) -> ServiceProcess:
    settings = {f"OBJNAV_DETECTOR_{k.upper()}": v for k, v in env.items()}
    settings["OBJNAV_DETECTOR_REDIS_URL"] = redis.url
    proc = ServiceProcess("detector", settings, free_port(), log_dir)
    proc.wait_responding(READY_TIMEOUT_S)
    return proc


def readiness(proc: ServiceProcess) -> httpx.Response:
    return httpx.get(f"{proc.url}/readyz", timeout=5.0)


def test_ground_truth_detector_over_http(redis: RedisServer, store: Store, tmp_path: Path) -> None:
    proc = start(redis, tmp_path, backend="ground-truth", category_aliases=json.dumps({"bed": "cot"}))
    try:
        wait_until(lambda: readiness(proc).status_code == 200, READY_TIMEOUT_S, "detector ready")
        semantic = np.zeros((30, 40), np.int32)
        semantic[2:6, 3:9] = 5
        key = store.put_frame(
            "it-1",
            {"rgb": np.zeros((30, 40, 3), np.uint8), "semantic": semantic},
            {"instance_categories": {"5": "bed"}},
        )
        with httpx.Client(base_url=proc.url, timeout=10.0) as http:
            client = DetectorClient(http)
            first = client.detect(key)
            assert [(d.category, d.box_xyxy_px) for d in first.detections] == [("cot", (3.0, 2.0, 9.0, 6.0))]
            assert first.cached is False and client.detect(key).cached is True
            with pytest.raises(ObjnavError) as info:
                client.detect("it-missing")
            assert info.value.code == "KEY_NOT_FOUND"
    finally:
        proc.stop()


def test_missing_weights_keep_the_process_up_and_not_ready(redis: RedisServer, tmp_path: Path) -> None:
    missing = tmp_path / "absent.onnx"
    proc = start(redis, tmp_path, weights=str(missing))
    try:
        wait_until(lambda: "model" in readiness(proc).json().get("checks", {}), READY_TIMEOUT_S, "readyz")
        response = readiness(proc)
        assert response.status_code == 503
        assert any(str(missing) in r for r in response.json()["reasons"])
        assert httpx.get(f"{proc.url}/healthz", timeout=5.0).status_code == 200
        assert "OBJNAV_DETECTOR_WEIGHTS" in proc.log_path.read_text()
    finally:
        proc.stop()
