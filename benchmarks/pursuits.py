"""Failed episodes that pursued a seen goal: did the agent stand inside the success region, and how far
from the goal instance's mapped cell?

    .venv/bin/python benchmarks/pursuits.py RUN_DIR [RUN_DIR ...] [--all]

RUN_DIR is an ``objnav eval --out`` folder with its per-episode folders (``episodes/*/``, each with
``result.json`` and ``trajectory.json``). For every failed episode (``--all``: every episode) whose
long-term goal was a goal instance at some step, from the trajectory and the simulator's own goal field
(the true distance to goal at every pose): the steps with an object goal, the steps among them spent
inside the success region (the scene's own rule: distance to goal 0 on Gibson, under 0.1 m on
procedural houses), the agent's straight-line distance from the nearest goal cell it was sent to at those
steps, and how many of those steps' forward moves failed. An agent that stood inside the success
region and did not stop lost an episode it had found: this is the evidence behind the blocked-goal
stop (docs/orchestrator.md, issue 19).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from analyze_decisions import GoalTruth

from objnav.geometry import MapGeometry
from services.sim.core import episode as ep
from services.sim.settings import SimSettings


def pursuit(folder: Path, settings: SimSettings, geometry: MapGeometry) -> dict[str, Any] | None:
    """One episode's row, or None when its goal was never an object goal."""
    result = json.loads((folder / "result.json").read_text())
    trajectory = json.loads((folder / "trajectory.json").read_text())
    goals, poses, collided = trajectory["goals"], trajectory["poses"], trajectory["collided"]
    pursued = [i for i, g in enumerate(goals) if g and g["kind"] == "object"]
    if not pursued:
        return None
    truth = GoalTruth(
        result["scene"], result["goal"], result["episode_index"], settings, start=result.get("start_scene")
    )
    c, s = math.cos(truth.start.yaw_rad), math.sin(truth.start.yaw_rad)
    inside, away_m, failed = [], [], 0
    for i in pursued:
        pose = poses[i]
        x_m = truth.start.x_m + c * pose["x_m"] - s * pose["y_m"]
        y_m = truth.start.y_m + s * pose["x_m"] + c * pose["y_m"]
        dtg_m = ep.distance_at(truth.field_m, truth.nav.frame, x_m, y_m)
        if (dtg_m == 0.0) if truth.scene.task is not None else (dtg_m < ep.SUCCESS_DISTANCE_M):
            inside.append(i)
            # the goal's nearest cell: since session 14 the goal is the instance's outline
            away_m.append(
                min(
                    math.hypot(gx - pose["x_m"], gy - pose["y_m"])
                    for gx, gy in (geometry.xy_of(*cell) for cell in goals[i]["cells"])
                )
            )
            failed += bool(i + 1 < len(collided) and collided[i + 1])
    return {
        "episode": folder.name,
        "success": bool(result["success"]),
        "stop_reason": result.get("stop_reason"),
        "object_steps": len(pursued),
        "steps_inside": len(inside),
        "first_inside": inside[0] if inside else None,
        "cell_m_min": round(min(away_m), 2) if away_m else None,
        "cell_m_max": round(max(away_m), 2) if away_m else None,
        "failed_moves_inside": failed,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--all", action="store_true", help="successes too")
    args = parser.parse_args()
    settings, geometry = SimSettings(), MapGeometry()
    for run in args.runs:
        folders = sorted(p for p in (run / "episodes").glob("*") if (p / "trajectory.json").is_file())
        if not folders:
            print(f"no episode folder with a trajectory under {run}/episodes", file=sys.stderr)
            return 1
        rows = []
        for folder in folders:
            if not args.all and json.loads((folder / "result.json").read_text())["success"]:
                continue
            row = pursuit(folder, settings, geometry)
            if row is not None:
                rows.append(row)
        stood = [r for r in rows if r["steps_inside"] and not r["success"]]
        print(f"{run}: {len(folders)} episodes; {len(rows)} listed pursued a goal instance")
        print(
            "| episode | success | stop reason | object-goal steps | of them inside the success region "
            "| first | m from the goal cell there | failed moves there |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            span = f"{r['cell_m_min']:.2f}-{r['cell_m_max']:.2f}" if r["steps_inside"] else ""
            print(
                f"| {r['episode']} | {r['success']} | {r['stop_reason']} | {r['object_steps']} "
                f"| {r['steps_inside']} | {r['first_inside'] if r['first_inside'] is not None else ''} "
                f"| {span} | {r['failed_moves_inside']} |"
            )
        print(f"\nfailed although the agent stood inside the success region: {len(stood)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
