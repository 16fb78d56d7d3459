"""Episode step time through the services (HTTP + Redis) vs every core in process, same episode, same run.

Starts a redis-server and the five services as real uvicorn processes, runs the same
episode both ways (deterministic: same scene, goal, index, policy seed), and prints the
median step time of each path, their ratio (target, issue 23: service path <= 1.10x), the
episode time, the median time per call of each service, and the minor page faults a step of the
services' processes (the in-process path: its own process). Target: at most 110 ms per step
through the services for llm-frontier with the yolo detector. ``--no-pipeline`` runs each
step's calls one after another (detection after the mapper's integration) instead of
overlapping them; ``--compare-pipeline`` runs both ways on both paths in the same run.

``--b-env KEY=VALUE,...`` starts a second set of services with these variables too ("services-b")
and runs its episodes between the first set's, so that a setting's effect is measured in the same
minutes (this machine's speed drifts by 10-20% from one minute to the next); it prints the median
step of every episode of each set, and their ratio.

    .venv/bin/python benchmarks/bench_orchestrator.py [--scene procgen:100000] [--goal bed]
        [--policy llm-frontier] [--detector yolo] [--max-steps 150] [--repeats 2]
        [--no-pipeline | --compare-pipeline] [--b-env OBJNAV_SIM_X=1,OBJNAV_MAPPER_Y=2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from contextlib import ExitStack
from pathlib import Path

from objnav.contracts.orchestrator import DetectorKind, EpisodeResult, EpisodeSpec, Policy
from objnav.native import preload_before_egl
from objnav.registry import SERVICES
from objnav.settings import ServiceName
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.orchestrator.episode import EpisodeRunner
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import http_ports, local_ports


def _start_services(
    redis_url: str, log_dir: Path, extra_env: dict[str, str] | None = None
) -> tuple[list[ServiceProcess], OrchestratorSettings]:
    procs: list[ServiceProcess] = []
    urls: dict[str, str] = {}
    ports = {name: free_port() for name in SERVICES if name != ServiceName.ORCHESTRATOR}
    for name, port in ports.items():
        urls[name.value] = f"http://127.0.0.1:{port}"
    for name, port in ports.items():
        prefix = SERVICES[name].settings_class().env_prefix()
        env = {
            f"{prefix}REDIS_URL": redis_url,
            f"{prefix}DETECTOR_URL": urls["detector"],
            **(extra_env or {}),
        }
        procs.append(ServiceProcess(name.value, env, port, log_dir))
    import httpx

    for proc in procs:
        proc.wait_responding(300)
        wait_until(lambda p=proc: httpx.get(f"{p.url}/readyz").status_code == 200, 300, f"{proc.name} ready")
    settings = OrchestratorSettings(
        redis_url=redis_url,
        sim_url=urls["sim"],
        mapper_url=urls["mapper"],
        detector_url=urls["detector"],
        scorer_url=urls["scorer"],
        planner_url=urls["planner"],
    )
    return procs, settings


def _minor_faults(pids: list[int]) -> int:
    """Minor page faults so far of these processes (Linux: /proc/<pid>/stat field 10; else 0)."""
    total = 0
    for pid in pids:
        try:
            total += int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[7])
        except (OSError, IndexError, ValueError):
            continue
    return total


def _line(label: str, result: EpisodeResult) -> str:
    timings = ", ".join(f"{k} {v:.1f}" for k, v in sorted(result.timings_ms.items()))
    return (
        f"{label:<12} steps {result.steps:>3}  median step {result.step_time_ms_median:7.1f} ms  "
        f"episode {result.wall_time_s:6.1f} s  success {result.success}  per call (ms): {timings}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="procgen:100000")
    parser.add_argument("--goal", default="bed")
    parser.add_argument("--policy", default=Policy.LLM_FRONTIER.value)
    parser.add_argument("--detector", default=DetectorKind.YOLO.value)
    parser.add_argument("--max-steps", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=2, help="episodes per path (alternating)")
    parser.add_argument("--no-pipeline", action="store_true", help="one call after another in each step")
    parser.add_argument("--compare-pipeline", action="store_true", help="both ways, same run")
    parser.add_argument("--b-env", default="", help="KEY=VALUE,...: a second set of services with these")
    args = parser.parse_args()
    b_env = dict(item.split("=", 1) for item in args.b_env.split(",") if item)
    modes = [True, False] if args.compare_pipeline else [not args.no_pipeline]
    preload_before_egl()
    spec = EpisodeSpec(
        scene=args.scene,
        goal=args.goal,
        policy=Policy(args.policy),
        detector=DetectorKind(args.detector),
        max_steps=args.max_steps,
    )
    redis = RedisServer()
    redis.start()
    procs: list[ServiceProcess] = []
    try:
        procs, settings = _start_services(redis.url, Path(tempfile.mkdtemp(prefix="objnav-bench-")))
        faults: dict[str, list[float]] = {}
        # the processes whose page faults a path's steps cost (render workers, the same both ways, left out)
        fault_pids = {"services": [p.proc.pid for p in procs], "in-process": [os.getpid()]}
        b_settings = None
        if b_env:
            b_procs, b_settings = _start_services(
                redis.url, Path(tempfile.mkdtemp(prefix="objnav-bench-b-")), b_env
            )
            fault_pids["services-b"] = [p.proc.pid for p in b_procs]
            procs += b_procs
        medians: dict[tuple[str, bool], list[float]] = {}
        actions: dict[tuple[str, bool], list[list[str]]] = {}
        with ExitStack() as stack:
            paths = [("services", stack.enter_context(http_ports(settings, spec.detector)))]
            if b_settings is not None:
                paths.append(("services-b", stack.enter_context(http_ports(b_settings, spec.detector))))
            paths.append(("in-process", stack.enter_context(local_ports(spec.detector))))
            for repeat in range(args.repeats):
                for pipeline in modes:
                    # each repeat starts with the next path, so no path always runs first
                    for label, wired in paths[repeat % len(paths) :] + paths[: repeat % len(paths)]:
                        before = _minor_faults(fault_pids[label])
                        result, trajectory = EpisodeRunner(wired.ports, pipeline=pipeline).run(spec)
                        per_step = (_minor_faults(fault_pids[label]) - before) / max(1, result.steps)
                        faults.setdefault(label, []).append(per_step)
                        medians.setdefault((label, pipeline), []).append(result.step_time_ms_median)
                        actions.setdefault((label, pipeline), []).append(trajectory.actions)
                        name = f"{label}{'' if pipeline else '/seq'}#{repeat}"
                        print(f"{_line(name, result)}, page faults {per_step:.0f} a step", flush=True)
        print()
        for pipeline in modes:
            service_ms = statistics.median(medians["services", pipeline])
            local_ms = statistics.median(medians["in-process", pipeline])
            print(
                f"{'pipelined' if pipeline else 'sequential'}: median step services {service_ms:.1f} ms, "
                f"in-process {local_ms:.1f} ms, ratio {service_ms / local_ms:.2f}x "
                f"(targets: <= 110 ms, <= 1.10x)"
            )
            if b_settings is not None:
                b_ms = statistics.median(medians["services-b", pipeline])
                print(
                    f"  services {service_ms:.1f} ms, services-b ({args.b_env}) {b_ms:.1f} ms: "
                    f"b / a {b_ms / service_ms:.3f}"
                    f"\n  every episode's median step, services: {medians['services', pipeline]}"
                    f"\n  services-b: {medians['services-b', pipeline]}"
                )
        for label, counts in faults.items():
            print(f"minor page faults a step, {label}: median {statistics.median(counts):.0f}")
        runs = [a for runs in actions.values() for a in runs]
        print(f"same actions in every episode: {all(a == runs[0] for a in runs)}")
    finally:
        for proc in procs:
            proc.stop()
        redis.stop()


if __name__ == "__main__":
    main()
