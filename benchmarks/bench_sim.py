"""Simulator benchmark: median time of one action (step + render + store in Redis) against the bare
pybullet ``getCameraImage`` of the same views, measured in the same run, for both render paths.

    .venv/bin/python benchmarks/bench_sim.py [--actions 200] [--backends egl,tiny] [--http]

An 8-room house at 640x480. "action" is ``LocalSimClient.act``: the step, the render in the scene's
renderer process, the frame's post-processing, lz4 encoding and Redis write (the episode state stays
in memory). "bare" is one in-process ``getCameraImage`` of the state that action reached, and nothing
else; the two alternate, so both see the same load on a shared machine. "http" (``--http``) adds
uvicorn, the REST route and the episode state in Redis.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.clients.sim import SimClient
from objnav.contracts.common import Action, Camera
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.sim.core.assets import export_assets
from services.sim.core.procgen import generate_house, plan_house
from services.sim.core.render import Backend, PybulletRenderer
from services.sim.local import LocalSimClient
from services.sim.settings import SimSettings

ROOMS = 8


def eight_room_seed() -> int:
    return next(s for s in range(100_000, 101_000) if len(plan_house(s)[0].rooms) == ROOMS)


def action_sequence(count: int, seed: int = 0) -> list[Action]:
    rng = np.random.default_rng(seed)
    choices = [Action.MOVE_FORWARD] * 5 + [
        Action.TURN_LEFT,
        Action.TURN_RIGHT,
        Action.LOOK_UP,
        Action.LOOK_DOWN,
    ]
    return [choices[int(i)] for i in rng.integers(len(choices), size=count)]


def interleaved(
    local: LocalSimClient, bare: PybulletRenderer, scene: str, actions: list[Action]
) -> tuple[list[float], list[float]]:
    """Each action, then the bare render of the state it reached: both see the same machine load."""
    first = local.create_episode(scene, "chair", 0)
    bare.render_raw(local.state(first.episode_id).agent)  # warm-up
    action_s, bare_s = [], []
    for action in actions:
        t0 = time.perf_counter()
        step = local.act(first.episode_id, action)
        action_s.append(time.perf_counter() - t0)
        agent = local.state(first.episode_id).agent
        t0 = time.perf_counter()
        bare.render_raw(agent)
        bare_s.append(time.perf_counter() - t0)
        if step.done:
            break
    return action_s, bare_s


def http_times(client: SimClient, scene: str, actions: list[Action]) -> list[float]:
    first = client.create_episode(scene, "chair", 0)
    times = []
    for action in actions:
        t0 = time.perf_counter()
        step = client.act(first.episode_id, action)
        times.append(time.perf_counter() - t0)
        if step.done:
            break
    return times


def ms(values: list[float]) -> str:
    return f"{1000 * statistics.median(values):7.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actions", type=int, default=200)
    parser.add_argument("--backends", default="egl,tiny")
    parser.add_argument("--http", action="store_true", help="also time the REST route through uvicorn")
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="also time OBJNAV_SIM_ISOLATE_RENDERER=never (EGL in the service process)",
    )
    args = parser.parse_args()
    seed = eight_room_seed()
    scene = f"procgen:{seed}"
    actions = action_sequence(args.actions)
    redis_server = RedisServer()
    redis_server.start()
    store = Store(connect(redis_server.url), ttl_s=600)
    print(f"scene {scene} ({ROOMS} rooms), up to {args.actions} actions, 640x480, medians")
    try:
        for name in args.backends.split(","):
            backend = Backend(name)
            local = LocalSimClient(SimSettings(redis_url=redis_server.url, renderer=name), store=store)
            assets_dir = Path(tempfile.mkdtemp())
            bare = PybulletRenderer(export_assets(generate_house(seed), assets_dir), Camera(), backend)
            try:
                action_s, bare_s = interleaved(local, bare, scene, actions)
            finally:
                bare.close()
                local.close()
            ratio = statistics.median(action_s) / statistics.median(bare_s)
            print(
                f"[{name:4s}] bare getCameraImage {ms(bare_s)}   action (step+render+store) {ms(action_s)}"
                f"   ratio {ratio:4.2f}   ({len(action_s)} actions)"
            )
            if name == "egl" and args.in_process:
                action_s, bare_s = _in_process(redis_server.url, store, scene, actions)
                ratio = statistics.median(action_s) / statistics.median(bare_s)
                print(
                    f"[egl, in process] bare {ms(bare_s)}   action {ms(action_s)}   ratio {ratio:4.2f}"
                )
            if args.http:
                print(f"[{name:4s}] http action {ms(_http(redis_server.url, name, scene, actions))}")
    finally:
        store.redis.close()
        redis_server.stop()


def _in_process(
    redis_url: str, store: Store, scene: str, actions: list[Action]
) -> tuple[list[float], list[float]]:
    """Renderer in this process (one EGL scene per process): the bare render uses the same client."""
    settings = SimSettings(redis_url=redis_url, isolate_renderer="never", scene_cache_size=1)
    local = LocalSimClient(settings, store=store)
    try:
        local.create_episode(scene, "chair", 1)
        renderer = local.world.scene(scene).renderer
        assert isinstance(renderer, PybulletRenderer)
        return interleaved(local, renderer, scene, actions)
    finally:
        local.close()


def _http(redis_url: str, backend: str, scene: str, actions: list[Action]) -> list[float]:
    env = {"OBJNAV_SIM_REDIS_URL": redis_url, "OBJNAV_SIM_RENDERER": backend}
    proc = ServiceProcess("sim", env, free_port(), Path(tempfile.mkdtemp()))
    try:
        proc.wait_responding(120)
        with httpx.Client(base_url=proc.url, timeout=120) as http:
            client = SimClient(http)
            wait_until(lambda: client.readiness()["ready"], 120, "sim ready")
            client.create_episode(scene, "chair", 1)  # warm-up: scene build, renderer process
            return http_times(client, scene, actions)
    finally:
        proc.stop()


if __name__ == "__main__":
    main()
