"""Mapper benchmark: integrate one 640x480 observation; frontiers with 200 stored observations.

Three ways, in the same run:

- ``core``: the bare cores on a map held in memory (``add_observation`` / ``frontiers_response``)
- ``in-process``: :class:`services.mapper.local.LocalMapper` (reads the frame from a MemoryStore)
- ``service``: a real uvicorn mapper over a real redis-server, through ``MapperClient``

Usage: ``.venv/bin/python benchmarks/bench_mapper.py [--repeats 40]``. Prints medians (ms) and
the service / core ratios. Scenes are closed-form rooms (tests/unit/mapper/scenes.py).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.clients.mapper import MapperClient
from objnav.contracts.common import Camera, Pose
from objnav.layout_map import LayoutMap
from objnav.memory_store import MemoryStore
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.mapper.core.config import MapperConfig
from services.mapper.core.episode import ContextQuery, ObservationRecord, add_observation, frontiers_response
from services.mapper.local import LocalMapper
from tests.unit.mapper.scenes import box_room, room_depth

CAMERA = Camera()
# a 10 m house-like room with three doorways and an inner wall
WALLS = [
    *box_room(5.0, [("east", -0.5, 0.5), ("north", 1.0, 2.0), ("west", 2.0, 3.0)]),
    ((-2.0, -5.0), (-2.0, 1.0)),
    ((1.0, 2.0), (4.0, 2.0)),
]


def walk(steps: int) -> list[Pose]:
    """A loop through the room: forward moves of 0.25 m and 30-degree turns."""
    poses, x, y, heading = [], 0.0, 0.0, 0.0
    for k in range(steps):
        if k % 4 == 3:
            heading += math.radians(30)
        else:
            nx, ny = x + 0.25 * math.cos(heading), y + 0.25 * math.sin(heading)
            if max(abs(nx), abs(ny)) < 4.3 and not (abs(nx + 2.0) < 0.4 and ny < 1.2):
                x, y = nx, ny
            else:
                heading += math.radians(90)
        poses.append(Pose(x_m=x, y_m=y, heading_rad=heading))
    return poses


def timed_ms(fn: Callable[[int], object], repeats: int) -> tuple[float, float]:
    """(median, minimum) wall time in ms; the minimum shows the cost without the shared machine's noise."""
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        fn(i)
        times.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(times), min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--observations", type=int, default=200)
    args = parser.parse_args()
    config = MapperConfig()
    poses = walk(args.observations)
    depths = [room_depth(CAMERA, p.x_m, p.y_m, p.heading_rad, WALLS) for p in poses]
    meta = [{"camera": CAMERA.model_dump(), "pose": p.model_dump()} for p in poses]

    redis = RedisServer()
    redis.start()
    store = Store(connect(redis.url), ttl_s=3600)
    memory = MemoryStore()
    frame_keys = []
    for k, (depth, m) in enumerate(zip(depths, meta, strict=True)):
        frame_keys.append(store.put_frame(f"bench-{k}", {"depth": depth}, m))
        memory.put_frame(f"bench-{k}", {"depth": depth}, m)

    log_dir = Path(tempfile.mkdtemp(prefix="bench-mapper-"))
    port = free_port()
    env = {"OBJNAV_MAPPER_REDIS_URL": redis.url, "OBJNAV_MAPPER_LOG_LEVEL": "warning"}
    service = ServiceProcess("mapper", env, port, log_dir)
    try:
        service.wait_responding(60)
        http = httpx.Client(base_url=service.url, timeout=30)
        wait_until(lambda: http.get("/readyz").status_code == 200, 30, "mapper ready")
        client = MapperClient(http)

        # -- 1. integrate one observation (into an episode already holding the walk) --
        core_layout = LayoutMap.empty()
        local = LocalMapper(memory, config)
        for k, pose in enumerate(poses):
            add_observation(core_layout, "core", frame_keys[k], depths[k], pose, CAMERA, config)
            local.integrate("local", frame_keys[k], pose)
            client.integrate("svc", frame_keys[k], pose)
        last = poses[-1]
        n = len(poses)

        def core_integrate(i: int) -> None:
            add_observation(core_layout, "core", frame_keys[i % n], depths[i % n], last, CAMERA, config)

        def local_integrate(i: int) -> None:
            local.integrate("local", frame_keys[i % n], last)

        def service_integrate(i: int) -> None:
            client.integrate("svc", frame_keys[i % n], last)

        # -- 2. frontiers with their observation lists (200 stored observations) --
        # keep the stored episodes at exactly the walk's observations for the frontier query
        local2 = LocalMapper(memory, config)
        for k, pose in enumerate(poses):
            local2.integrate("f", frame_keys[k], pose)
            client.integrate("f", frame_keys[k], pose)
        core_f = LayoutMap.empty()
        core_f_records: list[ObservationRecord] = []
        for k, pose in enumerate(poses):
            _, record = add_observation(core_f, "core", frame_keys[k], depths[k], pose, CAMERA, config)
            core_f_records.append(record)

        def core_frontiers_exact(_: int) -> None:
            frontiers_response("core", 1, core_f, core_f_records, config)

        def core_frontiers_context(_: int) -> None:
            frontiers_response("core", 1, core_f, core_f_records, config, ContextQuery({}, "bed"))

        svc_result = client.frontiers("f")
        assert svc_result == local2.frontiers("f"), "service and in-process disagree"
        results = {
            "integrate": {
                "core": timed_ms(core_integrate, args.repeats),
                "in-process": timed_ms(local_integrate, args.repeats),
                "service": timed_ms(service_integrate, args.repeats),
            },
            "frontiers": {
                "core": timed_ms(core_frontiers_exact, args.repeats),
                "in-process": timed_ms(lambda _: local2.frontiers("f"), args.repeats),
                "service": timed_ms(lambda _: client.frontiers("f"), args.repeats),
            },
            "frontiers, context (llm-value)": {
                "core": timed_ms(core_frontiers_context, args.repeats),
                "in-process": timed_ms(
                    lambda _: local2.frontiers("f", context=True, goal="bed"), args.repeats
                ),
                "service": timed_ms(lambda _: client.frontiers("f", context=True, goal="bed"), args.repeats),
            },
        }
        targets = {"integrate": 10.0, "frontiers": 50.0, "frontiers, context (llm-value)": 50.0}
        load_1m = os.getloadavg()[0]
        print(
            f"mapper benchmark: {args.repeats} repeats, median (min) in ms, {n} stored observations, "
            f"{os.cpu_count()} CPUs, load average {load_1m:.1f}"
        )
        print(
            f"frontier query found {len(svc_result.frontiers)} frontiers, "
            f"{sum(len(f.observation_keys) for f in svc_result.frontiers)} attached frames"
        )
        for name, row in results.items():
            (core, core_min), (local_ms, local_min), (svc, svc_min) = (
                row["core"],
                row["in-process"],
                row["service"],
            )
            print(
                f"{name:10s}\n  core {core:6.2f} ({core_min:6.2f})  "
                f"in-process {local_ms:6.2f} ({local_min:6.2f})  "
                f"service {svc:6.2f} ({svc_min:6.2f})  service/core {svc / core:4.2f}x "
                f"({svc_min / core_min:4.2f}x)  [target service < {targets[name]:.0f} ms, ratio <= 1.3x]"
            )
        http.close()
    finally:
        service.stop()
        redis.stop()


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
