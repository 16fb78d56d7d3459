"""Store round trip: put + get of a depth frame and a map through a real redis-server.

Prints the median round-trip time (ms) over repeats for each array, beside a plain
in-memory copy of the same array measured in the same run, and their ratio.
Target (issue 2): under 5 ms median for the 480x640 float32 depth frame.

    .venv/bin/python benchmarks/bench_store.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from objnav import keys
from objnav.store import Store, connect
from objnav.testing import redis_server


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(times)


def _room_depth_m() -> np.ndarray:
    """A plausible depth frame: floor plane, back wall at 4 m, a box, sensor noise."""
    rows, _ = np.mgrid[0:480, 0:640].astype(np.float32)
    floor = np.where(rows > 240, 0.88 * 554.0 / np.maximum(rows - 240, 1), 4.0)
    depth = np.minimum(floor, 4.0)
    depth[200:330, 250:420] = 2.1
    depth += np.random.default_rng(0).normal(0, 0.005, depth.shape).astype(np.float32)
    depth[depth > 5.0] = 0.0
    return depth.astype(np.float32)


def _map_uint8() -> np.ndarray:
    grid = np.zeros((960, 960), np.uint8)
    grid[300:700, 300:700] = 1
    grid[300:700:40, 300:700] = 2
    return grid


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    arrays = {
        "depth 480x640 float32 (room)": _room_depth_m(),
        "depth 480x640 float32 (white noise, worst case)": np.random.default_rng(1).random(
            (480, 640), dtype=np.float32
        ),
        "map 960x960 uint8": _map_uint8(),
    }
    with redis_server() as server:
        client = connect(server.url)
        store = Store(client, ttl_s=600)
        key = keys.episode("bench", "array")
        print(f"{'array':<48} {'redis put+get ms':>16} {'memory copy ms':>15} {'ratio':>8}")
        for name, array in arrays.items():

            def round_trip(a: np.ndarray = array) -> None:
                store.put_array(key, a)
                store.get_array(key)

            redis_ms = _median_ms(round_trip, args.repeats)
            copy_ms = _median_ms(lambda a=array: a.copy(), args.repeats)
            print(f"{name:<48} {redis_ms:>16.3f} {copy_ms:>15.4f} {redis_ms / copy_ms:>7.0f}x")
        client.close()


if __name__ == "__main__":
    main()
