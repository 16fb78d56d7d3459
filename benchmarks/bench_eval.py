"""Evaluation throughput: episodes per hour of ``objnav eval --workers 1`` and ``--workers 2``,
in process and through the services, on the same episodes, in one run.

Starts a redis-server and the six services (as ``objnav up`` does), then runs the same
``objnav eval`` (same scenes, goal, policy and step limit; a fresh run id each time, so
nothing is reused) with 1 and 2 workers, each way. Prints the wall time of each (worker
start-up included: an in-process worker loads the detector and the language model), the
episodes per hour, when the run was queued and its first result came (watched in Redis), and the
2-worker / 1-worker ratio (target, issue 23: >= 1.8x).

    .venv/bin/python benchmarks/bench_eval.py [--scenes procgen:100000-100003] [--goal bed]
        [--max-steps 40] [--paths in-process,services]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import redis
from bench_memory import start_system

from objnav.testing import RedisServer, ServiceProcess

TARGET_RATIO = 1.8


@dataclass
class EvalTimes:
    wall_s: float
    episodes: int
    episodes_summed_s: float
    """The episodes' own wall times, summed."""
    queued_s: float | None
    """When the run was queued in full (its config in Redis), from the command's start."""
    first_result_s: float | None


def run_eval(
    args: argparse.Namespace, env: dict[str, str], out: Path, workers: int, in_process: bool
) -> EvalTimes:
    """The times of one ``objnav eval``, watched through its Redis."""
    run_id = f"bench-eval-{os.getpid()}-{workers}-{int(in_process)}-{time.monotonic_ns()}"
    command = [sys.executable, "-m", "objnav", "eval", "--scenes", args.scenes, "--goals", args.goal,
               "--policy", args.policy, "--workers", str(workers), "--max-steps", str(args.max_steps),
               "--run-id", run_id, "--out", str(out)] + (["--in-process"] if in_process else [])
    client = redis.Redis.from_url(env["OBJNAV_ORCHESTRATOR_REDIS_URL"])
    queued_s = first_s = None
    started = time.perf_counter()
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while proc.poll() is None:
        now = time.perf_counter() - started
        if queued_s is None and client.exists(f"objnav:run:{run_id}:config"):
            queued_s = now
        if first_s is None and client.hlen(f"objnav:run:{run_id}:results"):
            first_s = now
        time.sleep(0.05)
    wall_s = time.perf_counter() - started
    client.close()
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, command)
    results = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines() if line]
    return EvalTimes(wall_s, len(results), sum(float(r["wall_time_s"]) for r in results), queued_s, first_s)


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="procgen:100000-100003")
    parser.add_argument("--goal", default="bed")
    parser.add_argument("--policy", default="llm-frontier")
    parser.add_argument("--max-steps", type=int, default=40)
    parser.add_argument("--paths", default="in-process,services")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    server = RedisServer()
    server.start()
    work = Path(tempfile.mkdtemp(prefix="objnav-bench-eval-"))
    procs: dict[str, ServiceProcess] = {}
    try:
        procs, env = start_system(server.url, 3600, work)
        child_env = {**os.environ, **env}
        for path in args.paths.split(","):
            rates: dict[int, float] = {}
            for workers in (1, 2):
                out = work / f"{path}-{workers}"
                times = run_eval(args, child_env, out, workers, path == "in-process")
                rates[workers] = times.episodes / times.wall_s * 3600.0
                summed_s = times.episodes_summed_s
                print(f"{path:<11} workers {workers}: {times.episodes} episodes in {times.wall_s:6.1f} s "
                      f"({rates[workers]:6.1f} episodes/h; episodes themselves {summed_s:6.1f} s summed; "
                      f"queued after {_seconds(times.queued_s)}, first result after "
                      f"{_seconds(times.first_result_s)}), load {os.getloadavg()[0]:.1f}", flush=True)
            ratio = rates[2] / rates[1]
            met = "met" if ratio >= TARGET_RATIO else "MISSED"
            print(f"{path:<11} 2 workers / 1 worker: {ratio:.2f}x (target >= {TARGET_RATIO}x: {met})")
    finally:
        for proc in procs.values():
            proc.stop()
        server.stop()


if __name__ == "__main__":
    main()
