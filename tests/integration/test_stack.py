"""The whole stack as real processes: redis-server + six uvicorn services.

Checks readiness of each, kills Redis (every service reports 503 naming Redis),
restarts Redis on the same port, and sees every service recover by itself.
Then `objnav up / status --json / down` leaves no process behind.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import psutil
import pytest

from objnav.registry import SERVICES
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until

pytestmark = pytest.mark.integration
READY_TIMEOUT_S = 180.0


def _ready(url: str) -> bool:
    try:
        return httpx.get(f"{url}/readyz", timeout=5.0).status_code == 200
    except httpx.HTTPError:
        return False


@pytest.fixture(scope="module")
def stack(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[RedisServer, dict[str, ServiceProcess]]]:
    redis = RedisServer()
    redis.start()
    log_dir = tmp_path_factory.mktemp("stack-logs")
    ports = {name.value: free_port() for name in SERVICES}
    procs: dict[str, ServiceProcess] = {}
    try:
        for name, spec in SERVICES.items():
            prefix = spec.settings_class().env_prefix()
            env = {f"{prefix}REDIS_URL": redis.url, f"{prefix}REDIS_TIMEOUT_S": "0.5"}
            for peer, port in ports.items():
                env[f"{prefix}{peer.upper()}_URL"] = f"http://127.0.0.1:{port}"
            procs[name.value] = ServiceProcess(name.value, env, ports[name.value], log_dir)
        for proc in procs.values():
            proc.wait_responding(READY_TIMEOUT_S)
        yield redis, procs
    finally:
        for proc in procs.values():
            proc.stop()
        redis.stop()


def test_every_service_becomes_ready(stack: tuple[RedisServer, dict[str, ServiceProcess]]) -> None:
    _, procs = stack
    for name, proc in procs.items():
        wait_until(lambda url=proc.url: _ready(url), READY_TIMEOUT_S, f"{name} ready")
        body = httpx.get(f"{proc.url}/readyz").json()
        assert body["service"] == name and body["checks"]["redis"] == "ok"
        assert "openapi" in httpx.get(f"{proc.url}/openapi.json").json()


def test_redis_loss_gives_503_with_reason_and_services_recover(
    stack: tuple[RedisServer, dict[str, ServiceProcess]],
) -> None:
    redis, procs = stack
    for proc in procs.values():
        wait_until(lambda url=proc.url: _ready(url), READY_TIMEOUT_S, f"{proc.name} ready")
    redis.kill()
    for proc in procs.values():
        response = httpx.get(f"{proc.url}/readyz", timeout=10.0)
        assert response.status_code == 503, proc.name
        assert any(r.startswith("redis: Redis unavailable") for r in response.json()["reasons"]), proc.name
        assert httpx.get(f"{proc.url}/healthz").status_code == 200  # alive, just not ready
    redis.start()
    for proc in procs.values():
        wait_until(lambda url=proc.url: _ready(url), 30.0, f"{proc.name} recovered")


def test_up_status_down_leave_nothing_behind(tmp_path: Path) -> None:
    env = {**os.environ, "OBJNAV_RUN_DIR": str(tmp_path / "run"), "OBJNAV_REDIS_PORT": str(free_port())}
    env.pop("OBJNAV_REDIS_URL", None)
    for spec in SERVICES.values():
        env[f"{spec.settings_class().env_prefix()}PORT"] = str(free_port())
    run = [sys.executable, "-m", "objnav"]
    try:
        up = subprocess.run([*run, "up"], env=env, capture_output=True, text=True, timeout=600)
        assert up.returncode == 0, up.stdout + up.stderr
        status = subprocess.run(
            [*run, "status", "--json"], env=env, capture_output=True, text=True, timeout=60
        )
        rows = json.loads(status.stdout)
        assert {r["name"] for r in rows} == {"redis", *(s.value for s in SERVICES)}
        assert all(r["ready"] and r["alive"] for r in rows), rows
        pids = [r["pid"] for r in rows]
        # A second `up` reuses what runs instead of starting duplicates.
        again = subprocess.run([*run, "up"], env=env, capture_output=True, text=True, timeout=600)
        assert again.returncode == 0
        assert [
            r["pid"]
            for r in json.loads(
                subprocess.run([*run, "status", "--json"], env=env, capture_output=True, text=True).stdout
            )
        ] == pids
    finally:
        down = subprocess.run([*run, "down"], env=env, capture_output=True, text=True, timeout=120)
    assert down.returncode == 0
    assert not [
        p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE
    ]
    assert not list((tmp_path / "run").glob("*.pid.json"))
    after = subprocess.run([*run, "status", "--json"], env=env, capture_output=True, text=True, timeout=60)
    assert after.returncode == 1 and not any(r["ready"] for r in json.loads(after.stdout))
