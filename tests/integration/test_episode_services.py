"""One real episode through every service (real uvicorn processes, real redis-server), by the CLI
and by the orchestrator's runs API."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from objnav.registry import SERVICES
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until

pytestmark = pytest.mark.integration
SCENE = "procgen:100000"


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[dict[str, str], dict[str, str]]]:
    redis = RedisServer()
    redis.start()
    ports = {name.value: free_port() for name in SERVICES}
    urls = {name: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    env: dict[str, str] = {}
    for name, spec in SERVICES.items():
        prefix = spec.settings_class().env_prefix()
        env[f"{prefix}REDIS_URL"] = redis.url
        for peer, url in urls.items():
            if peer != name.value:
                env[f"{prefix}{peer.upper()}_URL"] = url
    log_dir = tmp_path_factory.mktemp("episode-logs")
    procs = [ServiceProcess(name, env, port, log_dir) for name, port in ports.items()]
    try:
        for proc in procs:
            proc.wait_responding(300)
            wait_until(
                lambda p=proc: httpx.get(f"{p.url}/readyz").status_code == 200, 300, f"{proc.name} ready"
            )
        yield urls, env
    finally:
        for proc in procs:
            proc.stop()
        redis.stop()


def test_objnav_run_through_the_services(
    stack: tuple[dict[str, str], dict[str, str]], tmp_path: Path
) -> None:
    urls, env = stack
    out = tmp_path / "run"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "objnav",
            "run",
            "--scene",
            SCENE,
            "--goal",
            "bed",
            "--max-steps",
            "40",
            "--out",
            str(out),
            "--viewer",
        ],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["policy"] == "llm-frontier" and result["detector"] == "yolo"
    assert result["failure_reason"] is None and 0 < result["steps"] <= 40
    assert set(result["timings_ms"]) >= {"sim", "mapper", "detector", "planner"}
    for name in ("trajectory.json", "topdown.png", "animation.gif"):
        assert (out / name).stat().st_size > 0
    live = httpx.get(f"{urls['orchestrator']}/v1/episodes/{result['episode_id']}").json()
    assert live["step"] == result["steps"] and live["spec"]["scene"] == SCENE
    assert "results:" in done.stdout
    assert f"viewer: http://127.0.0.1:8100/viewer/episodes/{result['episode_id']}" in done.stderr


def test_runs_api_queues_works_and_reports(stack: tuple[dict[str, str], dict[str, str]]) -> None:
    urls, _ = stack
    api = urls["orchestrator"]
    body = {
        "scenes": SCENE,
        "goals": "tv",
        "policies": ["nearest-frontier"],
        "max_steps": 10,
        "detector": "ground-truth",
        "run_id": "api-run",
    }
    created = httpx.post(f"{api}/v1/runs", json=body, timeout=60)
    assert created.status_code == 202, created.text
    assert created.json()["total"] == 1

    def finished() -> bool:
        return bool(httpx.get(f"{api}/v1/runs/api-run").json()["finished"] == 1)

    wait_until(finished, 600, "the run finishing", poll_s=1.0)
    status = httpx.get(f"{api}/v1/runs/api-run").json()
    assert "nearest-frontier (ground-truth)" in status["table_md"]
    assert (
        httpx.post(f"{api}/v1/runs", json=body, timeout=60).json()["finished"] == 1
    )  # resumes: nothing redone


def test_runs_api_refuses_bad_requests_before_anything_starts(
    stack: tuple[dict[str, str], dict[str, str]],
) -> None:
    api = stack[0]["orchestrator"]
    bad_goal = httpx.post(f"{api}/v1/runs", json={"scenes": SCENE, "goals": "giraffe"}, timeout=30)
    assert bad_goal.status_code == 422 and bad_goal.json()["error"]["code"] == "UNKNOWN_GOAL"
    bad_policy = httpx.post(f"{api}/v1/runs", json={"scenes": SCENE, "policies": ["teleport"]}, timeout=30)
    assert bad_policy.status_code == 422
    bad_scene = httpx.post(f"{api}/v1/runs", json={"scenes": "mars:1"}, timeout=30)
    assert bad_scene.status_code == 422 and bad_scene.json()["error"]["code"] == "INVALID_SCENE"
    assert httpx.get(f"{api}/v1/runs/nope").status_code == 404
    assert httpx.get(f"{api}/v1/episodes/nope").json()["error"]["code"] == "EPISODE_NOT_FOUND"
