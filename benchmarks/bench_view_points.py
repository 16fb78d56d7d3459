"""View points marched in a window around each footprint against the whole grid: same cells, time.

For every goal category of every procedural house given, computes the view points both ways (the
whole-grid march is the code before commit 3933e29, kept here as the reference), counts the
(house, category) pairs whose cells differ (must be 0) and prints the median time a category
each way, and their ratio.

    .venv/bin/python benchmarks/bench_view_points.py [--seeds 100000-100011]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import AGENT_HEIGHT_M, AGENT_RADIUS_M, GOAL_CATEGORIES
from services.sim.core.geodesic import (
    VIEW_POINT_RADIUS_M,
    below_sight,
    footprint_mask,
    geodesic_field,
    sight_passable,
    view_points,
)
from services.sim.core.navgrid import NavGrid, build_navgrid
from services.sim.core.scene import SceneObject
from services.sim.settings import SimSettings
from services.sim.world import load_scene

SENSOR_HEIGHT_M = 0.88


def whole_grid(
    nav: NavGrid, objects: list[SceneObject], see_over: list[SceneObject]
) -> npt.NDArray[np.bool_]:
    passable = sight_passable(nav, see_over)
    near = np.zeros(nav.frame.shape, bool)
    for obj in objects:
        footprint = footprint_mask(nav.frame, obj)
        near |= geodesic_field(passable | footprint, footprint, nav.frame.cell_size_m) <= VIEW_POINT_RADIUS_M
    return near & nav.navigable


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="100000-100011", help="procedural seeds, FIRST-LAST")
    args = parser.parse_args()
    first, last = (int(v) for v in args.seeds.split("-"))
    old_ms: list[float] = []
    new_ms: list[float] = []
    differ = 0
    for seed in range(first, last + 1):
        scene = load_scene(f"procgen:{seed}", SimSettings().scene_dir)
        nav = build_navgrid(scene, AGENT_RADIUS_M, AGENT_HEIGHT_M)
        see_over = below_sight(scene.objects, SENSOR_HEIGHT_M)
        for goal in GOAL_CATEGORIES:
            instances = scene.instances_of(goal)
            if not instances:
                continue
            start = time.perf_counter()
            before = whole_grid(nav, instances, see_over)
            middle = time.perf_counter()
            after = view_points(nav, instances, see_over=see_over)
            end = time.perf_counter()
            old_ms.append((middle - start) * 1000.0)
            new_ms.append((end - middle) * 1000.0)
            if not np.array_equal(before, after):
                differ += 1
                print(f"procgen:{seed} {goal}: {int((before ^ after).sum())} cells differ")
    old, new = statistics.median(old_ms), statistics.median(new_ms)
    print(
        f"{len(old_ms)} (house, category) pairs, {differ} differ; median a category: "
        f"whole grid {old:.1f} ms, window {new:.1f} ms ({old / new:.1f}x)"
    )


if __name__ == "__main__":
    main()
