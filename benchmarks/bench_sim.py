"""Simulator benchmark: median time of one action (step + render + store in Redis) against the bare
pybullet ``getCameraImage`` of the same views, measured in the same run, for both render paths.

    .venv/bin/python benchmarks/bench_sim.py [--actions 200] [--backends egl,tiny] [--http]

An 8-room house at 640x480. "bare" renders the episode's own agent states with one in-process
pybullet client and nothing else; "action" is ``LocalSimClient.act`` (the step, the render in the
scene's renderer process, the lz4 encoding and the Redis write of the frame and the state is
in memory); "http" adds uvicorn, the REST route and the episode state in Redis.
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
from services.sim.core.agent import AgentState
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


def run_actions(client: object, scene: str, actions: list[Action]) -> tuple[list[float], str]:
    first = client.create_episode(scene, "chair", 0)  # type: ignore[attr-defined]
    times = []
    for action in actions:
        t0 = time.perf_counter()
        step = client.act(first.episode_id, action)  # type: ignore[attr-defined]
        times.append(time.perf_counter() - t0)
        if step.done:
            break
    return times, first.episode_id


def bare_times(scene_seed: int, states: list[AgentState], backend: Backend) -> list[float]:
    scene = generate_house(scene_seed)
    renderer = PybulletRenderer(export_assets(scene, Path(tempfile.mkdtemp())), Camera(), backend)
    try:
        renderer.render_raw(states[0])  # warm-up
        times = []
        for state in states:
            t0 = time.perf_counter()
            renderer.render_raw(state)
            times.append(time.perf_counter() - t0)
        return times
    finally:
        renderer.close()


def ms(values: list[float]) -> str:
    return f"{1000 * statistics.median(values):7.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actions", type=int, default=200)
    parser.add_argument("--backends", default="egl,tiny")
    parser.add_argument("--http", action="store_true", help="also time the REST route through uvicorn")
    args = parser.parse_args()
    seed = eight_room_seed()
    scene = f"procgen:{seed}"
    actions = action_sequence(args.actions)
    redis_server = RedisServer()
    redis_server.start()
    store = Store(connect(redis_server.url), ttl_s=600)
    print(f"scene {scene} ({ROOMS} rooms), {args.actions} actions, 640x480, medians")
    try:
        for name in args.backends.split(","):
            backend = Backend(name)
            settings = SimSettings(redis_url=redis_server.url, renderer=name)
            local = LocalSimClient(settings, store=store)
            try:
                local.create_episode(scene, "chair", 1)  # warm-up: scene build, renderer process
                times, episode_id = run_actions(local, scene, actions)
                states = list(local._states[episode_id].path_xy)
                replay = _replay_states(local, episode_id, actions[: len(times)])
            finally:
                local.close()
            bare = bare_times(seed, replay, backend)
            ratio = statistics.median(times) / statistics.median(bare)
            print(
                f"[{name:4s}] bare getCameraImage {ms(bare)}   action (step+render+store) {ms(times)}"
                f"   ratio {ratio:4.2f}   ({len(times)} actions, {len(states)} positions)"
            )
            if args.http:
                print(f"[{name:4s}] http action {ms(_http_times(redis_server.url, name, scene, actions))}")
    finally:
        store.redis.close()
        redis_server.stop()


def _replay_states(local: LocalSimClient, episode_id: str, actions: list[Action]) -> list[AgentState]:
    """The agent states the episode went through (re-derived from its start and actions)."""
    from services.sim.core import episode as ep

    state = local._states[episode_id]
    nav = local.world.scene(state.scene_id).nav
    s = ep.EpisodeState(
        state.episode_id,
        state.scene_id,
        state.goal,
        state.episode_index,
        state.start,
        state.start,
        state.geodesic_start_m,
    )
    out = []
    for action in actions:
        s, _ = ep.advance(s, action, nav)
        out.append(s.agent)
    return out


def _http_times(redis_url: str, backend: str, scene: str, actions: list[Action]) -> list[float]:
    env = {"OBJNAV_SIM_REDIS_URL": redis_url, "OBJNAV_SIM_RENDERER": backend}
    proc = ServiceProcess("sim", env, free_port(), Path(tempfile.mkdtemp()))
    try:
        proc.wait_responding(120)
        with httpx.Client(base_url=proc.url, timeout=120) as http:
            client = SimClient(http)
            wait_until(lambda: client.readiness()["ready"], 120, "sim ready")
            client.create_episode(scene, "chair", 1)
            return run_actions(client, scene, actions)[0]
    finally:
        proc.stop()


if __name__ == "__main__":
    main()
