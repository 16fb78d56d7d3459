"""One robot-API step (``POST /v1/agents/{id}/steps``) against one ``objnav run`` step, side by side.

For each repeat, the same episode runs twice through the same services: once as ``objnav run``
runs it (the episode loop stepping the sim, ``EpisodeRunner`` over HTTP), then as a robot would
(the frames that episode rendered, replayed through the orchestrator's step API, timed at the
client: upload included). Score caches are emptied before each path so neither reuses the
other's language-model scores. Prints the median step of each path, their ratio (target: robot
<= 1.15x objnav run), a run step without the sim's act (the robot path has none, it uploads a frame
instead), and whether the two action sequences are the same. It also compares the same work on both
paths: the robot step inside the orchestrator against the run step less its ``sim.act`` call.

    .venv/bin/python benchmarks/bench_robot_step.py [--scene procgen:100000] [--goal bed]
        [--policy llm-frontier] [--detector yolo] [--max-steps 150] [--repeats 2] [--running]

``--running`` uses the services of ``OBJNAV_ORCHESTRATOR_*`` (e.g. ``objnav up``) instead of
starting a redis-server and the six services here.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

from objnav import keys
from objnav.clients.agents import AgentClient
from objnav.contracts.agents import AgentRequest
from objnav.contracts.common import Camera, Pose
from objnav.contracts.orchestrator import DetectorKind, EpisodeResult, EpisodeSpec, Policy
from objnav.native import preload_before_egl
from objnav.registry import SERVICES
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.orchestrator.episode import EpisodeRunner, Trajectory
from services.orchestrator.ports import Ports
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import http_ports


@contextmanager
def _started_services() -> Iterator[tuple[OrchestratorSettings, str]]:
    redis = RedisServer()
    redis.start()
    log_dir = Path(tempfile.mkdtemp(prefix="objnav-bench-robot-"))
    ports = {name.value: free_port() for name in SERVICES}
    urls = {name: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    env: dict[str, str] = {}
    for spec in SERVICES.values():
        prefix = spec.settings_class().env_prefix()
        env[f"{prefix}REDIS_URL"] = redis.url
        for peer, url in urls.items():
            env[f"{prefix}{peer.upper()}_URL"] = url
    procs = [ServiceProcess(name, env, port, log_dir) for name, port in ports.items()]
    try:
        for proc in procs:
            proc.wait_responding(300)
            wait_until(
                lambda p=proc: httpx.get(f"{p.url}/readyz").status_code == 200, 300, f"{proc.name} ready"
            )
        settings = OrchestratorSettings(
            redis_url=redis.url, **{f"{n}_url": u for n, u in urls.items() if n != "orchestrator"}
        )
        yield settings, urls["orchestrator"]
    finally:
        for proc in procs:
            proc.stop()
        redis.stop()


@contextmanager
def _running_services() -> Iterator[tuple[OrchestratorSettings, str]]:
    settings = OrchestratorSettings()
    yield settings, f"http://127.0.0.1:{settings.resolved_port()}"


def _forget_scores(store: Store) -> None:
    found = store.keys_matching(f"{keys.PREFIX}:cache:score:*", 100_000)
    for start in range(0, len(found), 1000):
        store.delete(*found[start : start + 1000])


def _replay(
    agents: AgentClient, store: Store, spec: EpisodeSpec, trajectory: Trajectory
) -> tuple[list[str], list[float], list[float]]:
    """The recorded frames through a robot session: its actions, client and server step times (ms)."""
    first = store.get_frame_meta(trajectory.frame_keys[0])
    request = AgentRequest(
        goal=spec.goal,
        camera=Camera(**first["camera"]),
        policy=spec.policy,
        detector=DetectorKind.YOLO,
        seed=spec.seed,
        max_steps=spec.max_steps,
        goal_min_frames=spec.goal_min_frames,
    )
    frames = [store.get_frame(k, ["rgb", "depth"]) for k in trajectory.frame_keys[: len(trajectory.actions)]]
    agent_id = agents.open(request).agent_id
    actions: list[str] = []
    client_ms: list[float] = []
    server_ms: list[float] = []
    try:
        for i, frame in enumerate(frames):
            tick = time.perf_counter()
            answer = agents.step(
                agent_id,
                i,
                Pose(**trajectory.poses[i]),
                frame["rgb"],  # type: ignore[arg-type]
                frame["depth"],  # type: ignore[arg-type]
                collided=trajectory.collided[i],
            )
            client_ms.append((time.perf_counter() - tick) * 1000.0)
            server_ms.append(answer.step_ms)
            actions.append(answer.action.value)
            if answer.action.value != trajectory.actions[i] or answer.done:
                break  # past a different action the recording no longer applies
    finally:
        agents.close(agent_id)
    return actions, client_ms, server_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="procgen:100000")
    parser.add_argument("--goal", default="bed")
    parser.add_argument("--policy", default=Policy.LLM_FRONTIER.value)
    parser.add_argument("--detector", default=DetectorKind.YOLO.value, choices=[DetectorKind.YOLO.value])
    parser.add_argument("--max-steps", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--running", action="store_true", help="use running services (objnav up)")
    args = parser.parse_args()
    preload_before_egl()
    spec = EpisodeSpec(
        scene=args.scene,
        goal=args.goal,
        policy=Policy(args.policy),
        detector=DetectorKind(args.detector),
        max_steps=args.max_steps,
    )
    ratios: list[float] = []
    same_work: list[float] = []
    with _running_services() if args.running else _started_services() as (settings, orchestrator):
        store = Store(connect(settings.redis_url, settings.redis_timeout_s), settings.episode_ttl_s)
        with (
            http_ports(settings, spec.detector) as wired,
            httpx.Client(base_url=orchestrator, timeout=120) as http,
        ):
            agents = AgentClient(http)
            for repeat in range(args.repeats):
                _forget_scores(store)
                result, trajectory, loop_ms = _run(wired.ports, spec)
                _forget_scores(store)
                actions, client_ms, server_ms = _replay(agents, store, spec, trajectory)
                run_ms = result.step_time_ms_median
                robot_ms = statistics.median(client_ms)
                ratios.append(robot_ms / run_ms)
                same_work.append(statistics.median(server_ms) / statistics.median(loop_ms))
                same = actions == trajectory.actions
                print(
                    f"#{repeat}: objnav run {result.steps} steps, median step {run_ms:.1f} ms "
                    f"({statistics.median(loop_ms):.1f} ms without the sim's act), success {result.success}; "
                    f"robot API {len(actions)} steps, median step {robot_ms:.1f} ms at the client "
                    f"({statistics.median(server_ms):.1f} ms in the orchestrator); ratio {ratios[-1]:.2f}x; "
                    f"actions {'the same' if same else 'DIFFERENT'}"
                    + (
                        ""
                        if same
                        else f" (first difference at step {_first_difference(actions, trajectory)})"
                    ),
                    flush=True,
                )
    print(f"\nmedian ratio robot / objnav run step: {statistics.median(ratios):.2f}x (target <= 1.15x)")
    print(
        f"robot step in the orchestrator / run step without the sim's act (the same work, no rendering, "
        f"no upload): {statistics.median(same_work):.2f}x"
    )


def _run(ports: Ports, spec: EpisodeSpec) -> tuple[EpisodeResult, Trajectory, list[float]]:
    """The episode as ``objnav run`` steps it, and each step's time without its ``sim.act`` (ms)."""
    ends: list[float] = []
    runner = EpisodeRunner(ports, on_step=lambda state, trajectory: ends.append(time.perf_counter()))
    result, trajectory = runner.run(spec)
    acts_ms = runner.caller.timings_ms["sim"]  # one per action, then the metrics call
    loop_ms = [(ends[i] - ends[i - 1]) * 1000.0 - acts_ms[i] for i in range(1, len(ends))]
    return result, trajectory, loop_ms


def _first_difference(actions: list[str], trajectory: Trajectory) -> int:
    return next(
        (i for i, (a, b) in enumerate(zip(actions, trajectory.actions, strict=False)) if a != b), len(actions)
    )


if __name__ == "__main__":
    main()
