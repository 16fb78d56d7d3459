"""Exploration coverage on Gibson houses: explored share of the reachable floor against steps.

One episode per house (the first of ``generate_episodes(houses, seed, 1)``: the start of the
Gibson episode file's episode 0 for each house), in process, with the ground-truth detector whose
detections of the goal category are withheld, so the policy explores for the whole step budget
instead of stopping at the goal. Prints, per house and on average, the explored share of the floor
the agent can reach from its start, every ``--every`` steps; writes JSON and a PNG plot.

    .venv/bin/python benchmarks/coverage.py --houses 'gibson:*' --max-steps 300 --out runs/coverage
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, Policy
from objnav.contracts.sim import ScenePose
from objnav.geometry import MapGeometry
from services.orchestrator.core.coverage import (
    FloorGrid,
    explored_fraction,
    floor_in_episode_cells,
    reachable_from,
)
from services.orchestrator.episode import EpisodeRunner, LoopState, Trajectory
from services.orchestrator.ports import Ports
from services.orchestrator.wiring import local_ports
from services.sim.gibson.cli import expand_scenes
from services.sim.gibson.episodes import generate_episodes


class WithoutGoal:
    """A detector port that never reports the goal category: the agent explores to the step limit."""

    def __init__(self, inner: Any, goal: str) -> None:
        self.inner, self.goal = inner, goal

    def detect(self, frame_key: str) -> Any:
        response = self.inner.detect(frame_key)
        kept = [d for d in response.detections if d.category != self.goal]
        return response.model_copy(update={"detections": kept})


def run_house(ports: Ports, episode: Any, policy: Policy, max_steps: int, every: int) -> dict[str, Any]:
    """``ports``: in-process ones (the sim's world gives the scene's floor)."""
    loaded = ports.sim.world.scene(episode.scene)  # type: ignore[attr-defined]
    nav = loaded.nav
    start = episode.start
    floor = FloorGrid(
        nav.frame.x_min_m, nav.frame.y_max_m, nav.frame.cell_size_m,
        reachable_from(nav.navigable, nav.frame.cell_of(start.x_m, start.y_m)),
    )
    rows, cols = floor_in_episode_cells(floor, (start.x_m, start.y_m), start.yaw_rad, MapGeometry())
    curve: list[tuple[int, float]] = []

    def on_step(state: LoopState, trajectory: Trajectory) -> None:
        if state.step.step % every == 0:
            explored = ports.mapper.layout_map(state.episode_id).explored
            curve.append((state.step.step, explored_fraction(explored, rows, cols)))

    hidden = Ports(
        sim=ports.sim, mapper=ports.mapper, detector=WithoutGoal(ports.detector, episode.goal),
        scorer=ports.scorer, planner=ports.planner,
    )
    spec = EpisodeSpec(
        scene=episode.scene, goal=episode.goal, episode_index=episode.episode_index, policy=policy,
        detector=DetectorKind.GROUND_TRUTH, max_steps=max_steps,
        start_scene=ScenePose(x_m=start.x_m, y_m=start.y_m, yaw_rad=start.yaw_rad),
    )
    tick = time.perf_counter()
    result, trajectory = EpisodeRunner(hidden, on_step=on_step).run(spec)
    rules = Counter(str(d.get("rule")) for d in trajectory.decisions)
    return {
        "scene": episode.scene,
        "goal": episode.goal,
        "reachable_m2": float(floor.reachable.sum()) * floor.cell_size_m**2,
        "curve": curve,
        "path_length_m": result.path_length_m,
        "failure": result.failure_reason,
        "seconds": round(time.perf_counter() - tick, 1),
        "decision_rules": dict(rules),
    }


def at_step(curve: list[list[float]] | list[tuple[int, float]], step: int) -> float:
    """Explored share at ``step`` (the last value at or before it; an episode that ended early keeps
    its last value)."""
    value = 0.0
    for s, f in curve:
        if s <= step:
            value = f
    return value


def plot(houses: list[dict[str, Any]], max_steps: int, path: Path) -> None:
    w, h, m = 640, 400, 40
    img = np.full((h, w, 3), 255, np.uint8)
    cv2.rectangle(img, (m, m // 2), (w - m // 2, h - m), (0, 0, 0), 1)

    def xy(step: float, frac: float) -> tuple[int, int]:
        return int(m + step / max_steps * (w - 1.5 * m)), int(h - m - frac * (h - 1.5 * m))

    for house in houses:
        pts = [xy(s, f) for s, f in house["curve"]]
        for a, b in itertools.pairwise(pts):
            cv2.line(img, a, b, (190, 190, 190), 1, cv2.LINE_AA)
    steps = sorted({s for house in houses for s, _ in house["curve"]})
    mean = [(s, float(np.mean([at_step(house["curve"], s) for house in houses]))) for s in steps]
    pts = [xy(s, f) for s, f in mean]
    for a, b in itertools.pairwise(pts):
        cv2.line(img, a, b, (200, 60, 20), 2, cv2.LINE_AA)
    cv2.line(img, xy(0, 0.85), xy(max_steps, 0.85), (60, 160, 60), 1)
    title = "explored share of reachable floor vs step (grey: houses, blue: mean; green: 0.85)"
    cv2.putText(img, title, (m, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for frac in (0.0, 0.5, 1.0):
        cv2.putText(img, f"{frac:.1f}", (4, xy(0, frac)[1] + 4), font, 0.4, (0, 0, 0), 1)
    for step in range(0, max_steps + 1, 100):
        cv2.putText(img, str(step), (xy(step, 0)[0] - 8, h - m + 16), font, 0.4, (0, 0, 0), 1)
    cv2.imwrite(str(path), img)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--houses", default="gibson:*")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (0: the 125-episode file's)")
    parser.add_argument("--policy", type=Policy, default=Policy.NEAREST_FRONTIER)
    parser.add_argument("--max-steps", type=int, default=300)
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--report-steps", default="50,100,150,200,250,300")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    episodes = generate_episodes(expand_scenes(args.houses), args.seed, 1)
    report_steps = [int(s) for s in args.report_steps.split(",")]
    houses: list[dict[str, Any]] = []
    with local_ports(DetectorKind.GROUND_TRUTH) as wired:
        for episode in episodes:
            house = run_house(wired.ports, episode, args.policy, args.max_steps, args.every)
            houses.append(house)
            shares = " ".join(f"{at_step(house['curve'], s):.2f}" for s in report_steps)
            area = house["reachable_m2"]
            fallbacks = sum(n for rule, n in house["decision_rules"].items() if "random" in rule)
            far = sum(n for rule, n in house["decision_rules"].items() if "beyond range" in rule)
            print(
                f"{house['scene']:<24} {area:6.1f} m2  {shares}  ({house['seconds']} s; "
                f"{fallbacks} random-sample fallbacks, {far} beyond range)",
                flush=True,
            )
            record = {"args": vars(args) | {"policy": args.policy.value}, "houses": houses}
            (out / "coverage.json").write_text(json.dumps(record, indent=1))
    mean = {s: float(np.mean([at_step(h["curve"], s) for h in houses])) for s in report_steps}
    print("mean explored share at step " + ", ".join(f"{s}: {v:.3f}" for s, v in mean.items()))
    plot(houses, args.max_steps, out / "coverage.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
