"""Re-score finished episodes with the view points an agent sees over low furniture.

Until commit "view points over low furniture" the simulator measured an object's 1 m view-point
radius through free floor only, so a coffee table in front of a couch (or a nightstand beside a
bed) counted like a wall: the spot in front of the table, 0.9 m from the couch and in full sight
of it, was no view point, and an agent that stopped there failed. Habitat's view points are the
navigable points near the object from which it is visible, and the simulator now measures the
radius over furniture lower than the camera (``services.sim.core.geodesic.below_sight``).

This script takes an ``objnav eval`` output folder produced before that change and re-scores
every episode under the new view points, without running anything again: the episode's start
is recomputed exactly as it was drawn (checked against the recorded geodesic start distance),
its last pose and whether it ended with ``stop`` come from ``trajectory.json``, and success, DTG
and SPL (shortest path to the *new* view points) follow PROTOCOL.md. It prints both tables side
by side. The starts stay those of the old rule (drawn at least 3 m from the old view points).

    .venv/bin/python benchmarks/rescore_view_points.py runs/val12-yolo [--json-out FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analyze_decisions import GoalTruth  # noqa: E402

from objnav.contracts.common import GOAL_CATEGORIES, Camera  # noqa: E402
from services.sim.core import episode as ep  # noqa: E402
from services.sim.core.geodesic import below_sight, goal_field  # noqa: E402
from services.sim.settings import SimSettings  # noqa: E402


def scene_xy(truth: GoalTruth, pose: dict[str, float]) -> tuple[float, float]:
    """Episode-frame pose -> scene-frame (x, y)."""
    c, s = math.cos(truth.start.yaw_rad), math.sin(truth.start.yaw_rad)
    x_e, y_e = float(pose["x_m"]), float(pose["y_m"])
    return truth.start.x_m + c * x_e - s * y_e, truth.start.y_m + s * x_e + c * y_e


def rescore(folder: Path, settings: SimSettings) -> list[dict[str, Any]]:
    truths: dict[tuple[str, str, int], tuple[GoalTruth, Any]] = {}
    rows = []
    for result_path in sorted(folder.glob("episodes/*/result.json")):
        result = json.loads(result_path.read_text())
        if result.get("failure_reason") or not result["scene"].startswith("procgen:"):
            continue
        key = (result["scene"], result["goal"], int(result["episode_index"]))
        if key not in truths:
            truth = GoalTruth(*key, settings)
            instances = truth.scene.instances_of(key[1])
            see_over = below_sight(truth.scene.objects, Camera().sensor_height_m)
            truths[key] = (truth, goal_field(truth.nav, instances, see_over)[1])
        truth, new_field = truths[key]
        if abs(truth.geodesic_start_m - float(result["geodesic_start_m"])) > 1e-6:
            raise SystemExit(f"{result_path}: the start could not be recomputed (geodesic start differs)")
        trajectory = json.loads((result_path.parent / "trajectory.json").read_text())
        stopped = bool(trajectory["actions"]) and trajectory["actions"][-1] == "stop"
        x, y = scene_xy(truth, trajectory["poses"][-1])
        old_dtg = ep.distance_at(truth.field_m, truth.nav.frame, x, y)
        if abs(old_dtg - float(result["dtg_m"])) > 1e-6:
            raise SystemExit(f"{result_path}: the last pose does not reproduce the recorded DTG")
        dtg = ep.distance_at(new_field, truth.nav.frame, x, y)
        shortest = ep.distance_at(new_field, truth.nav.frame, truth.start.x_m, truth.start.y_m)
        success = stopped and dtg < ep.SUCCESS_DISTANCE_M
        rows.append(
            {
                **{k: result[k] for k in ("episode_key", "policy", "detector", "goal", "scene")},
                "old": {"success": result["success"], "spl": result["spl"], "dtg_m": result["dtg_m"]},
                "new": {
                    "success": success,
                    "spl": ep.spl(success, shortest, float(result["path_length_m"])),
                    "dtg_m": dtg,
                    "geodesic_start_m": shortest,
                },
            }
        )
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[f"{r['policy']} ({r['detector']})"].append(r)
    lines = [
        "| method | episodes | SR old -> new | SPL old -> new | DTG (m) old -> new |",
        "|---|---|---|---|---|",
    ]
    for name, group in groups.items():
        n = len(group)
        figures = [
            " -> ".join(f"{sum(float(r[v][m]) for r in group) / n:.3f}" for v in ("old", "new"))
            for m in ("success", "spl", "dtg_m")
        ]
        lines.append(f"| {name} | {n} | " + " | ".join(figures) + " |")
    lines += ["", "SR per goal category, old -> new:", ""]
    lines.append("| method | " + " | ".join(GOAL_CATEGORIES) + " |")
    lines.append("|---" * (len(GOAL_CATEGORIES) + 1) + "|")
    for name, group in groups.items():
        cells = []
        for goal in GOAL_CATEGORIES:
            of_goal = [r for r in group if r["goal"] == goal]
            if not of_goal:
                cells.append("-")
                continue
            old = sum(r["old"]["success"] for r in of_goal) / len(of_goal)
            new = sum(r["new"]["success"] for r in of_goal) / len(of_goal)
            cells.append(f"{old:.2f} -> {new:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--json-out", type=Path, default=None)
    args = parser.parse_args()
    rows = rescore(args.run_dir, SimSettings())
    print(f"{args.run_dir}: {len(rows)} episodes re-scored")
    print(table(rows))
    if args.json_out:
        args.json_out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
