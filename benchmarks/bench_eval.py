"""Evaluation throughput: episodes per hour of ``objnav eval --workers 1`` and ``--workers 2``,
in process and through the services, on the same episodes, in one run.

Starts a redis-server and the six services (as ``objnav up`` does), then runs the same
``objnav eval`` (same scenes, goal, policy and step limit; a fresh run id each time, so
nothing is reused) with 1 and 2 workers, each way. Prints the wall time of each (worker
start-up included: an in-process worker loads the detector and the language model), the
episodes per hour, and the 2-worker / 1-worker ratio (target, issue 23: >= 1.8x).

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
from pathlib import Path

from bench_memory import start_system

from objnav.testing import RedisServer, ServiceProcess

TARGET_RATIO = 1.8


def run_eval(
    args: argparse.Namespace, env: dict[str, str], out: Path, workers: int, in_process: bool
) -> tuple[float, int, float]:
    """(wall s, episodes finished, summed episode wall s) of one ``objnav eval``."""
    run_id = f"bench-eval-{os.getpid()}-{workers}-{int(in_process)}-{time.monotonic_ns()}"
    command = [sys.executable, "-m", "objnav", "eval", "--scenes", args.scenes, "--goals", args.goal,
               "--policy", args.policy, "--workers", str(workers), "--max-steps", str(args.max_steps),
               "--run-id", run_id, "--out", str(out)] + (["--in-process"] if in_process else [])
    started = time.perf_counter()
    subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall_s = time.perf_counter() - started
    results = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines() if line]
    return wall_s, len(results), sum(float(r["wall_time_s"]) for r in results)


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
                wall_s, episodes, episode_s = run_eval(args, child_env, out, workers, path == "in-process")
                rates[workers] = episodes / wall_s * 3600.0
                print(f"{path:<11} workers {workers}: {episodes} episodes in {wall_s:6.1f} s "
                      f"({rates[workers]:6.1f} episodes/h; episodes themselves {episode_s:6.1f} s summed), "
                      f"load {os.getloadavg()[0]:.1f}", flush=True)
            ratio = rates[2] / rates[1]
            met = "met" if ratio >= TARGET_RATIO else "MISSED"
            print(f"{path:<11} 2 workers / 1 worker: {ratio:.2f}x (target >= {TARGET_RATIO}x: {met})")
    finally:
        for proc in procs.values():
            proc.stop()
        server.stop()


if __name__ == "__main__":
    main()
