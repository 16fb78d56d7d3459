"""Memory of the whole system: each process's RSS and PSS, and Redis's memory per active episode.

Starts a redis-server and the six services as real uvicorn processes (as ``objnav up`` does),
with a short episode time-to-live, then prints RSS and PSS (``/proc/<pid>/smaps_rollup``; PSS
splits pages shared between processes, e.g. library code, so PSS sums to the machine's real
use) of every process and its children (the sim's render worker):

1. at rest, once every service is ready;
2. during and after one episode (``objnav run`` through the services: what scripts/run.sh does),
   with Redis's ``used_memory`` at its peak during the episode;
3. during a 2-worker evaluation (``objnav eval --workers 2 --in-process``: each worker holds
   every core), the peak of each worker;
4. after the time-to-live: Redis's ``used_memory`` and the keys left.

Targets (issue 23): the system at rest after one episode <= 2.0 GB RSS; scorer <= 700 MB;
detector <= 350 MB; one in-process evaluation worker <= 1.0 GB; Redis <= 20 MB per active
episode and nothing of an episode left after its time-to-live.

    .venv/bin/python benchmarks/bench_memory.py [--scene procgen:100000] [--goal bed]
        [--max-steps 80] [--ttl-s 60] [--eval-scenes procgen:100000-100001] [--skip-eval]
        [--scorer-runtimes torch,onnx,onnx:int8-weights]

``--scorer-runtimes``: measure everything once per scorer runtime (``OBJNAV_SCORER_RUNTIME`` of
the services and the evaluation workers; ``onnx:<precision>`` also sets
``OBJNAV_SCORER_ONNX_PRECISION``), one after the other in the same run: a fresh Redis and fresh
services each time; the verdicts of each are printed at the end.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import psutil
import redis

from objnav.registry import SERVICES
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until

MIB = 1024 * 1024
TARGETS_MB = {"system": 2000.0, "scorer": 700.0, "detector": 350.0, "worker": 1000.0, "redis/episode": 20.0}


def rss_pss_mb(pid: int) -> tuple[float, float]:
    """(RSS, PSS) of one process in MiB, from ``/proc/<pid>/smaps_rollup``; (0, 0) once it is gone."""
    values = {"Rss:": 0.0, "Pss:": 0.0}
    try:
        with open(f"/proc/{pid}/smaps_rollup") as handle:
            for line in handle:
                parts = line.split()
                if parts and parts[0] in values:
                    values[parts[0]] = int(parts[1]) / 1024.0
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        pass
    return values["Rss:"], values["Pss:"]


def labelled_tree(label: str, pid: int) -> dict[str, int]:
    """``label`` -> pid, plus ``label/<child name>#i`` for its live descendants (the render worker)."""
    out = {label: pid}
    try:
        children = psutil.Process(pid).children(recursive=True)
    except psutil.Error:
        return out
    names: Counter[str] = Counter()
    for child in children:
        try:
            cmd = " ".join(child.cmdline())
        except psutil.Error:
            continue
        name = "render-worker" if "render_worker" in cmd else ("worker" if " worker" in cmd else child.name())
        out[f"{label}/{name}#{names[name]}"] = child.pid
        names[name] += 1
    return out


class Peaks:
    """The highest RSS and PSS seen of each labelled process while sampling runs."""

    def __init__(self, roots: Callable[[], dict[str, int]], client: redis.Redis, interval_s: float = 0.5):
        self.roots, self.client, self.interval_s = roots, client, interval_s
        self.rss: dict[str, float] = {}
        self.pss: dict[str, float] = {}
        self.redis_used_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            for label, pid in self.roots().items():
                rss, pss = rss_pss_mb(pid)
                self.rss[label] = max(self.rss.get(label, 0.0), rss)
                self.pss[label] = max(self.pss.get(label, 0.0), pss)
            self.redis_used_mb = max(self.redis_used_mb, used_memory_mb(self.client))
            self._stop.wait(self.interval_s)

    @contextmanager
    def sampling(self) -> Iterator[Peaks]:
        self._thread.start()
        try:
            yield self
        finally:
            self._stop.set()
            self._thread.join()


def used_memory_mb(client: redis.Redis) -> float:
    return float(client.info("memory")["used_memory"]) / MIB  # type: ignore[index]


def key_kinds(client: redis.Redis) -> Counter[str]:
    """Keys by their first two parts (``objnav:frame``, ``objnav:episode``, ``objnav:cache``)."""
    kinds: Counter[str] = Counter()
    for key in client.scan_iter(count=1000):
        kinds[":".join(key.decode().split(":")[:2])] += 1
    return kinds


def table(title: str, rows: dict[str, tuple[float, float]]) -> float:
    """Print one snapshot; returns the RSS total."""
    print(f"\n{title}\n{'process':<34} {'RSS MB':>8} {'PSS MB':>8}")
    for label, (rss, pss) in sorted(rows.items()):
        print(f"{label:<34} {rss:8.1f} {pss:8.1f}")
    total_rss = sum(r for r, _ in rows.values())
    total_pss = sum(p for _, p in rows.values())
    print(f"{'total':<34} {total_rss:8.1f} {total_pss:8.1f}")
    return total_rss


def verdict(name: str, value_mb: float) -> str:
    target = TARGETS_MB[name]
    met = "met" if value_mb <= target else "MISSED"
    return f"{name} {value_mb:.0f} MB (target <= {target:.0f} MB: {met})"


def start_system(
    redis_url: str, ttl_s: int, log_dir: Path, scorer_runtime: str = "auto"
) -> tuple[dict[str, ServiceProcess], dict[str, str]]:
    ports = {name: free_port() for name in SERVICES}
    urls = {name.value: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    env: dict[str, str] = {}
    for name in SERVICES:
        prefix = SERVICES[name].settings_class().env_prefix()
        env |= {f"{prefix}REDIS_URL": redis_url, f"{prefix}EPISODE_TTL_S": str(ttl_s)}
    env |= {f"OBJNAV_ORCHESTRATOR_{n.upper()}_URL": u for n, u in urls.items() if n != "orchestrator"}
    env["OBJNAV_SCORER_DETECTOR_URL"] = urls["detector"]
    runtime, _, precision = scorer_runtime.partition(":")
    env["OBJNAV_SCORER_RUNTIME"] = runtime
    if precision:
        env["OBJNAV_SCORER_ONNX_PRECISION"] = precision
    procs = {name.value: ServiceProcess(name.value, env, port, log_dir) for name, port in ports.items()}
    for proc in procs.values():
        proc.wait_responding(300)
        wait_until(lambda p=proc: httpx.get(f"{p.url}/readyz").status_code == 200, 300, f"{proc.name} ready")
    return procs, env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="procgen:100000")
    parser.add_argument("--goal", default="bed")
    parser.add_argument("--max-steps", type=int, default=80)
    parser.add_argument("--ttl-s", type=int, default=60, help="episode time-to-live of every service")
    parser.add_argument("--eval-scenes", default="procgen:100000-100001")
    parser.add_argument("--skip-eval", action="store_true")
    parser.add_argument("--scorer-runtimes", default="auto", help="comma-separated: auto, torch, onnx")
    args = parser.parse_args()
    verdicts: list[str] = []
    for runtime in [r.strip() for r in args.scorer_runtimes.split(",") if r.strip()]:
        print(f"\n==== scorer runtime {runtime}: machine {os.cpu_count()} cores, load average "
              f"{os.getloadavg()[0]:.1f} at start")
        lines = measure(args, runtime)
        verdicts += [f"scorer runtime {runtime}:", *(f"  {line}" for line in lines)]
    print("\n" + "\n".join(verdicts))


def measure(args: argparse.Namespace, runtime: str) -> list[str]:
    """Every figure of the system with this scorer runtime; returns the verdict lines."""
    server = RedisServer()
    server.start()
    client = redis.Redis.from_url(server.url)
    work = Path(tempfile.mkdtemp(prefix="objnav-bench-memory-"))
    procs: dict[str, ServiceProcess] = {}
    try:
        procs, env = start_system(server.url, args.ttl_s, work, runtime)

        def system() -> dict[str, int]:
            roots: dict[str, int] = {"redis": server.proc.pid if server.proc else 0}
            for name, proc in procs.items():
                roots |= labelled_tree(name, proc.proc.pid)
            return roots

        def snapshot() -> dict[str, tuple[float, float]]:
            return {label: rss_pss_mb(pid) for label, pid in system().items()}

        scorer = httpx.get(f"{procs['scorer'].url}/readyz").json()["info"]
        print(f"scorer: runtime {scorer.get('runtime')}, model {scorer.get('model')}, {scorer.get('source')}")
        table("at rest, every service ready", snapshot())
        base_redis_mb = used_memory_mb(client)
        child_env = {**os.environ, **env}
        run = [sys.executable, "-m", "objnav", "run", "--scene", args.scene, "--goal", args.goal,
               "--max-steps", str(args.max_steps), "--no-animation", "--out", str(work / "run")]
        with Peaks(system, client).sampling() as episode, (work / "run.log").open("wb") as log:
            subprocess.run(run, env=child_env, check=True, stdout=subprocess.DEVNULL, stderr=log)
        ended_at = time.monotonic()
        after = snapshot()
        total = table("at rest after one episode (objnav run through the services)", after)
        print("peaks during the episode (RSS MB): " + ", ".join(
            f"{k} {v:.0f}" for k, v in sorted(episode.rss.items())))
        per_episode_mb = episode.redis_used_mb - base_redis_mb
        print(f"redis used_memory: at rest {base_redis_mb:.1f} MB, peak during the episode "
              f"{episode.redis_used_mb:.1f} MB (+{per_episode_mb:.1f} MB for one active episode), after it "
              f"{used_memory_mb(client):.1f} MB; keys {dict(key_kinds(client))}")
        lines = [verdict("system", total), verdict("scorer", after["scorer"][0]),
                 verdict("detector", after["detector"][0]), verdict("redis/episode", per_episode_mb)]
        if not args.skip_eval:
            lines.append(run_eval(args, child_env, work, client))
        ended_ttl = ended_at + args.ttl_s + 2
        while time.monotonic() < ended_ttl:
            time.sleep(1.0)
        kinds = key_kinds(client)
        print(f"\nafter the time-to-live ({args.ttl_s} s): redis used_memory {used_memory_mb(client):.1f} MB,"
              f" keys {dict(kinds)} (episode and frame keys left: "
              f"{kinds['objnav:episode'] + kinds['objnav:frame']})")
        print(f"load average at the end: {os.getloadavg()[0]:.1f}")
        return lines
    finally:
        for proc in procs.values():
            proc.stop()
        server.stop()


def run_eval(args: argparse.Namespace, env: dict[str, str], work: Path, client: redis.Redis) -> str:
    command = [sys.executable, "-m", "objnav", "eval", "--scenes", args.eval_scenes, "--goals", args.goal,
               "--workers", "2", "--in-process", "--max-steps", str(args.max_steps), "--out",
               str(work / "eval"), "--policy", "llm-frontier"]
    with (work / "eval.log").open("wb") as log, subprocess.Popen(
        command, env=env, stdout=subprocess.DEVNULL, stderr=log
    ) as proc:
        peaks = Peaks(lambda: labelled_tree("eval", proc.pid), client)
        with peaks.sampling():
            proc.wait()
    if proc.returncode != 0:
        raise RuntimeError(f"objnav eval failed; see {work / 'eval.log'}")
    workers = {k: v for k, v in peaks.rss.items() if "/worker" in k}
    print("\nduring `objnav eval --workers 2 --in-process` (peak per process)")
    print(f"{'process':<34} {'RSS MB':>8} {'PSS MB':>8}")
    for label in sorted(peaks.rss):
        print(f"{label:<34} {peaks.rss[label]:8.1f} {peaks.pss[label]:8.1f}")
    return verdict("worker", max(workers.values(), default=float("nan")))


if __name__ == "__main__":
    main()
