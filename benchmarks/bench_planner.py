"""Planner speed: per-step planning time over a scripted 300-step episode on a 960 x 960 map.

The episode: a procedurally laid out house (rooms, doors, furniture) that the agent
discovers as it goes (obstacles revealed by ray casting within a 79 degree, 5 m field of
view, as the mapper would), a sequence of point goals in other rooms, then an object goal.
The agent follows the cached planner's actions with a body of radius 0.18 m that cannot
slide along walls. At every step the same input (map, pose, stuck state) is also planned

- ``full``: the whole 960 x 960 map, FMM recomputed (no window, no cache): the baseline;
- ``window``: FMM recomputed on the agent/goal window, no cache;
- ``cached``: window and distance-field cache (the service's default),

and the actions are compared with the baseline's. With ``--service`` the same steps
also go through a real planner process (uvicorn) and a real redis-server: the map is
written to Redis as the mapper would (not timed), then ``POST /v1/plan`` is timed end
to end (map read and decode, stuck state read and write, HTTP).

    .venv/bin/python benchmarks/bench_planner.py [--steps 300] [--repeats 3] [--seed 0] [--service]
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
import numpy.typing as npt

from objnav import keys
from objnav.clients.planner import PlannerClient
from objnav.contracts.common import AGENT_RADIUS_M, FORWARD_STEP_M, TURN_ANGLE_DEG, Action, Pose
from objnav.contracts.planner import Goal, GoalKind, PlanOptions, PlanRequest, PlanStatus
from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.planner.core.cache import FieldCache
from services.planner.core.planner import MapGrids, Planner
from services.planner.core.stuck import EpisodeState

GEO = MapGeometry()
HFOV_RAD = math.radians(79.0)
VISION_CELLS = 100
STEPS_PER_GOAL = 40


def house(rng: np.random.Generator) -> tuple[BoolGrid, list[tuple[float, float]], npt.NDArray[np.int64]]:
    """World obstacles of a 3 x 3-room house around the origin, point goals, an object's cells."""
    world = np.zeros((GEO.size_cells, GEO.size_cells), bool)
    room_m, rooms = 5.0, 3
    half = room_m * rooms / 2
    r_top, c_left = GEO.cell_of(-half, half)
    r_bot, c_right = GEO.cell_of(half, -half)
    world[r_top : r_bot + 1, [c_left, c_right]] = True
    world[[r_top, r_bot], c_left : c_right + 1] = True
    room_cells = int(room_m / GEO.cell_size_m)
    door = int(1.0 / GEO.cell_size_m)
    for k in range(1, rooms):  # interior walls with one door per room side
        col = c_left + k * room_cells
        row = r_top + k * room_cells
        world[r_top:r_bot, col] = True
        world[row, c_left:c_right] = True
        for j in range(rooms):
            offset = int(rng.integers(door, room_cells - 2 * door))
            world[r_top + j * room_cells + offset : r_top + j * room_cells + offset + door, col] = False
            world[row, c_left + j * room_cells + offset : c_left + j * room_cells + offset + door] = False
    goals: list[tuple[float, float]] = []
    for i in range(rooms):
        for j in range(rooms):
            cx, cy = -half + (j + 0.5) * room_m, half - (i + 0.5) * room_m
            for _ in range(3):  # furniture, kept clear of the room centre
                w, h = rng.integers(8, 25, size=2)
                fx, fy = cx + rng.uniform(-1.8, 1.8), cy + rng.uniform(-1.8, 1.8)
                if math.hypot(fx - cx, fy - cy) < 1.2:
                    continue
                r, c = GEO.cell_of(fx, fy)
                world[r : r + h, c : c + w] = True
            if (i, j) != (1, 1):
                goals.append((cx + rng.uniform(-0.5, 0.5), cy + rng.uniform(-0.5, 0.5)))
    order = rng.permutation(len(goals))
    r, c = GEO.cell_of(-half + 0.5 * room_m + 1.5, half - 0.5 * room_m - 1.0)
    world[r : r + 12, c : c + 20] = True  # the goal object: a bed-sized box in the first room
    obj = np.argwhere(world[r : r + 12, c : c + 20]) + np.array([r, c])
    return world, [goals[k] for k in order], obj


def reveal(world: BoolGrid, known: BoolGrid, pose: Pose) -> None:
    """Add the obstacles the camera sees (first hit along 80 rays) to ``known``."""
    row, col = GEO.cell_of(pose.x_m, pose.y_m)
    angles = pose.heading_rad + np.linspace(-HFOV_RAD / 2, HFOV_RAD / 2, 80)
    dist = np.arange(1, VISION_CELLS + 1)
    rows = np.rint(row - np.sin(angles)[:, None] * dist).astype(int).clip(0, GEO.size_cells - 1)
    cols = np.rint(col + np.cos(angles)[:, None] * dist).astype(int).clip(0, GEO.size_cells - 1)
    hits = world[rows, cols]
    first = np.where(hits.any(axis=1), hits.argmax(axis=1), -1)
    for ray, k in enumerate(first):
        if k >= 0:
            known[rows[ray, k], cols[ray, k]] = True


def body_hits(world: BoolGrid, x_m: float, y_m: float) -> bool:
    row, col = GEO.cell_of(x_m, y_m)
    radius = math.ceil(AGENT_RADIUS_M / GEO.cell_size_m)
    patch = world[row - radius : row + radius + 1, col - radius : col + radius + 1]
    yy, xx = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    return bool((patch & (np.hypot(yy, xx) * GEO.cell_size_m <= AGENT_RADIUS_M)).any())


def move(world: BoolGrid, pose: Pose, action: Action | None) -> tuple[Pose, bool]:
    if action == Action.MOVE_FORWARD:
        x = pose.x_m + FORWARD_STEP_M * math.cos(pose.heading_rad)
        y = pose.y_m + FORWARD_STEP_M * math.sin(pose.heading_rad)
        if body_hits(world, x, y):
            return pose, True
        return Pose(x_m=x, y_m=y, heading_rad=pose.heading_rad), False
    turn = {Action.TURN_LEFT: 1.0, Action.TURN_RIGHT: -1.0}.get(action, 0.0) if action else 0.0
    heading_rad = pose.heading_rad + turn * math.radians(TURN_ANGLE_DEG)
    return Pose(x_m=pose.x_m, y_m=pose.y_m, heading_rad=heading_rad), False


@dataclass
class Run:
    times_ms: dict[str, list[float]]
    same_action: dict[str, int]
    recomputed: int
    steps: int
    goals_done: int
    collisions: int
    statuses: dict[str, int]


@dataclass
class Service:
    store: Store
    client: PlannerClient


@contextmanager
def planner_service() -> Iterator[Service]:
    """A redis-server and one planner process (uvicorn) on free ports."""
    redis = RedisServer()
    redis.start()
    proc = ServiceProcess(
        "planner", {"OBJNAV_PLANNER_REDIS_URL": redis.url}, free_port(), Path(tempfile.mkdtemp())
    )
    try:
        proc.wait_responding(60.0)
        with httpx.Client(base_url=proc.url, timeout=30.0) as http:
            wait_until(lambda: http.get("/readyz").status_code == 200, 30.0, "planner ready")
            client = connect(redis.url)
            yield Service(Store(client, ttl_s=3600), PlannerClient(http))
            client.close()
    finally:
        proc.stop()
        redis.stop()


def episode(steps: int, seed: int, service: Service | None = None) -> Run:
    rng = np.random.default_rng(seed)
    world, points, obj = house(rng)
    known = np.zeros_like(world)
    no_collision = np.zeros_like(world)
    variants = {
        "full": (Planner(), PlanOptions(window_margin_cells=0, use_cache=False)),
        "window": (Planner(), PlanOptions(use_cache=False)),
        "cached": (Planner(FieldCache()), PlanOptions()),
    }
    names = [*variants, "service"] if service else list(variants)
    times: dict[str, list[float]] = {name: [] for name in names}
    same = {name: 0 for name in names}
    episode_id = f"bench-{seed}"
    layout = LayoutMap(known, np.zeros_like(known), no_collision, GEO)
    if service:
        service.client.reset(episode_id)
    statuses: dict[str, int] = {}
    state, pose, collided = EpisodeState(), Pose(x_m=0.0, y_m=0.0, heading_rad=0.0), False
    goal_index, goal_steps, recomputed, goals_done, collisions = 0, 0, 0, 0, 0
    for step in range(steps):
        reveal(world, known, pose)
        grids = MapGrids(known, no_collision, GEO, version=step + 1)  # the mapper writes every step
        index = goal_index % (len(points) + 1)  # the points, then the object, then again
        if index < len(points):
            kind, goal = GoalKind.POINT, np.array([GEO.cell_of(*points[index])])
        else:
            kind, goal = GoalKind.OBJECT, obj
        before = state.to_json()
        plans = {}
        for name, (planner, options) in variants.items():
            run_state = state if name == "cached" else EpisodeState.from_json(before)
            t0 = time.perf_counter()
            plans[name] = planner.plan(grids, pose, kind, goal, options, run_state, collided, "bench")
            times[name].append((time.perf_counter() - t0) * 1e3)
        if service:
            # The mapper's write (not timed), then the planner's whole HTTP step.
            service.store.update_versioned(keys.episode(episode_id, MAP_PART), lambda _: layout.to_fields())
            cells = [(int(r), int(c)) for r, c in goal]
            request = PlanRequest(
                episode_id=episode_id, pose=pose, goal=Goal(kind=kind, cells=cells), collided=collided
            )
            t0 = time.perf_counter()
            answer = service.client.plan(request)
            times["service"].append((time.perf_counter() - t0) * 1e3)
            same["service"] += answer.action == plans["full"].action
        for name in variants:
            same[name] += plans[name].action == plans["full"].action
        plan = plans["cached"]
        recomputed += plan.recomputed
        statuses[plan.status.value] = statuses.get(plan.status.value, 0) + 1
        goal_steps += 1
        if plan.status != PlanStatus.MOVING or goal_steps >= STEPS_PER_GOAL:
            goals_done += plan.status == PlanStatus.REACHED
            goal_index, goal_steps = goal_index + 1, 0
            if plan.action in (None, Action.STOP):
                continue
        pose, collided = move(world, pose, plan.action)
        collisions += collided
    return Run(times, same, recomputed, steps, goals_done, collisions, statuses)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3, help="episodes (seeds seed..seed+repeats-1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--service", action="store_true", help="also time POST /v1/plan on a real process")
    args = parser.parse_args()
    with planner_service() if args.service else _nothing() as service:
        runs = [episode(args.steps, args.seed + k, service) for k in range(args.repeats)]
    names = list(runs[0].times_ms)
    medians = {name: [statistics.median(run.times_ms[name]) for run in runs] for name in names}
    agree = {name: [run.same_action[name] / run.steps for run in runs] for name in names if name != "full"}
    for k, run in enumerate(runs):
        p90 = sorted(run.times_ms["cached"])[int(0.9 * run.steps)]
        timing = ", ".join(f"{name} {medians[name][k]:.1f}" for name in names)
        same = ", ".join(f"{name} {agree[name][k]:.3f}" for name in agree)
        print(
            f"episode seed={args.seed + k}: median ms {timing} (cached p90 {p90:.1f}); field recomputed "
            f"on {run.recomputed}/{run.steps} steps; identical actions {same}; statuses {run.statuses}; "
            f"goals reached {run.goals_done}; collisions {run.collisions}"
        )
    overall = {name: statistics.median(values) for name, values in medians.items()}
    print(f"\n{GEO.size_cells}x{GEO.size_cells} map, {args.steps} steps x {args.repeats} episodes "
          "(median over episodes of the per-episode median)")
    print("median per-step planning time: " + ", ".join(f"{n} {v:.1f} ms" for n, v in overall.items()))
    print("speed-up over full recompute: " + ", ".join(
        f"{n} {overall['full'] / overall[n]:.1f}x" for n in names if n != "full"))
    print("identical actions vs full recompute: " + ", ".join(
        f"{n} {statistics.mean(v):.3f}" for n, v in agree.items()))


@contextmanager
def _nothing() -> Iterator[None]:
    yield None


if __name__ == "__main__":
    main()
