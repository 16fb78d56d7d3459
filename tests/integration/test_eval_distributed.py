"""`objnav eval` with real worker processes over a real Redis: SIGKILL a worker mid-run, lose nothing,
count nothing twice; re-running the same command keeps what finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import redis

from objnav.testing import RedisServer, wait_until

pytestmark = pytest.mark.integration
ARGS = [
    "eval",
    "--scenes",
    "procgen:100000-100001",
    "--goals",
    "bed,tv",
    "--episodes-per-goal",
    "1",
    "--policy",
    "nearest-frontier",
    "--detector",
    "ground-truth",
    "--max-steps",
    "15",
    "--in-process",
    "--claim-idle-s",
    "3",
    "--run-id",
    "kill-test",
]


def _results(url: str) -> dict[bytes, bytes]:
    client = redis.Redis.from_url(url)
    try:
        return client.hgetall("objnav:run:kill-test:results")  # type: ignore[return-value]
    finally:
        client.close()


def test_killed_worker_loses_nothing_and_nothing_counts_twice(tmp_path: Path) -> None:
    server = RedisServer()
    server.start()
    env = {**os.environ, "OBJNAV_ORCHESTRATOR_REDIS_URL": server.url}
    out = tmp_path / "eval"
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "objnav", *ARGS, "--workers", "2", "--out", str(out)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        wait_until(lambda: len(_results(server.url)) >= 1 or proc.poll() is not None, 600, "a first result")
        workers = [c for c in psutil.Process(proc.pid).children() if "worker" in " ".join(c.cmdline())]
        assert len(workers) == 2, "eval should run two worker processes"
        os.kill(workers[0].pid, signal.SIGKILL)
        output, _ = proc.communicate(timeout=900)
        assert proc.returncode == 0, output
        lines = (out / "results.jsonl").read_text().splitlines()
        keys = [json.loads(line)["episode_key"] for line in lines]
        total = len(keys)
        assert total >= 2 and len(set(keys)) == total
        assert len(_results(server.url)) == total
        summary = json.loads((out / "summary.json").read_text())
        assert (
            summary["nearest-frontier (ground-truth)"]["all"]["episodes"]
            + summary["nearest-frontier (ground-truth)"]["all"]["system_failures"]
            == total
        )
        table = (out / "table.md").read_text()
        assert table.startswith("## run kill-test")
        ended = table.split("How the episodes ended:")[1]
        label = "| nearest-frontier (ground-truth) |"
        row = next(line for line in ended.splitlines() if line.startswith(label))
        assert sum(int(n) for n in row.strip(" |").split(" | ")[1:]) == total  # every episode has one outcome

        started = time.monotonic()
        again = subprocess.run(
            [sys.executable, "-m", "objnav", *ARGS, "--workers", "1", "--out", str(out)],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert again.returncode == 0, again.stdout + again.stderr
        assert f"{total} already finished, 0 queued" in again.stderr
        assert (out / "results.jsonl").read_text().splitlines() == lines
        assert time.monotonic() - started < 300
    finally:
        server.stop()
