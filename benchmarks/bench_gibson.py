"""Gibson scenes benchmark: import, scene build, frame and episode-generation times, with a
procedural house rendered in the same run as the baseline.

    .venv/bin/python benchmarks/bench_gibson.py [--frames 24] [--repeats 3]

- import: ``import_info`` of the shared train_info.pbz2 (safe unpickler + validation + npz/JSON
  writes) into a temporary folder, median over ``--repeats``;
- build: ``build_scene`` per training house (map -> meshes), median and max over the 25;
- render: one 640x480 frame (EGL or software, in the scene's renderer process) at random
  navigable poses of the smallest, a middle and the largest house, against procgen:3;
- episodes: ``generate_episodes`` of 5 episodes per house for all 25 houses.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.native import preload_before_egl
from services.sim.core.agent import AgentState
from services.sim.gibson.build import build_scene
from services.sim.gibson.episodes import HouseTasks, generate_episodes
from services.sim.gibson.importer import import_info, imported_houses, load_house
from services.sim.gibson.settings import GibsonSettings
from services.sim.settings import SimSettings
from services.sim.world import World

RENDER_HOUSES = ("gibson:Benevolence", "gibson:Allensville", "gibson:Lindenwood")
BASELINE = "procgen:3"


def _ms(seconds: list[float]) -> str:
    return f"median {statistics.median(seconds) * 1e3:.0f} ms, max {max(seconds) * 1e3:.0f} ms"


def render_times(world: World, scene_id: str, frames: int) -> list[float]:
    loaded = world.scene(scene_id)
    cells = np.argwhere(loaded.nav.navigable)
    rng = np.random.default_rng(0)
    loaded.render(AgentState(*loaded.nav.frame.xy_of(*cells[0]), 0.0))  # warm the renderer process
    out = []
    for r, c in cells[rng.choice(len(cells), frames, replace=False)]:
        state = AgentState(*loaded.nav.frame.xy_of(int(r), int(c)), float(rng.uniform(-math.pi, math.pi)))
        t = time.perf_counter()
        loaded.render(state)
        out.append(time.perf_counter() - t)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    preload_before_egl()
    data = GibsonSettings().data / "train_info.pbz2"
    with tempfile.TemporaryDirectory() as tmp:
        times = []
        for i in range(args.repeats):
            t = time.perf_counter()
            import_info(data, Path(tmp) / f"r{i}")
            times.append(time.perf_counter() - t)
        out = Path(tmp) / "r0"
        print(f"import {data.name} (25 houses): median {statistics.median(times):.2f} s over {args.repeats}")
        builds, faces = [], []
        for house in imported_houses(out):
            m = load_house(out, house)
            t = time.perf_counter()
            scene = build_scene(m)
            builds.append(time.perf_counter() - t)
            faces.append(sum(len(p.mesh.faces) for p in scene.structure))
        print(
            f"build_scene per house: {_ms(builds)}; "
            f"structure faces median {int(np.median(faces))}, max {max(faces)}"
        )
        houses = HouseTasks(GibsonSettings(data=data.parent, scene_dir=out))
        t = time.perf_counter()
        episodes = generate_episodes([f"gibson:{h}" for h in imported_houses(out)], 0, 5, houses)
        print(
            f"generate_episodes: {len(episodes)} episodes in {time.perf_counter() - t:.2f} s "
            "(house grids built once per house)"
        )
    world = World(SimSettings())
    try:
        base = render_times(world, BASELINE, args.frames)
        print(f"render {BASELINE} ({world.backend.value}): {_ms(base)} over {args.frames} frames")
        for scene_id in RENDER_HOUSES:
            got = render_times(world, scene_id, args.frames)
            ratio = statistics.median(got) / statistics.median(base)
            print(f"render {scene_id}: {_ms(got)}; {ratio:.2f}x the procedural house")
    finally:
        world.close()


if __name__ == "__main__":
    main()
