"""How often the agent pushed against something: runs of forward moves that left it where it was.

    .venv/bin/python benchmarks/blocked_moves.py RUN_OUT [RUN_OUT ...] [--min-run 20]

RUN_OUT is an ``objnav eval --out`` folder (``episodes/<key>/result.json`` and ``trajectory.json``).
A blocked forward move is a ``move_forward`` after which the recorded pose is the same as before it.
Per run: episodes, failures, episodes with a run of at least ``--min-run`` blocked forward moves in a
row (and how many of them failed), and all blocked forward moves in those episodes. A to-and-fro run is
turns that alternate left, right, left, ... (the agent dithering in place); episodes with one of at least
``--min-run`` turns are counted the same way. A move back is a forward move that took the agent to
where it stood two forward moves before (to and fro between two cells, e.g. overshooting a gap);
episodes with at least ``--min-back`` of them are counted the same way.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def longest_blocked_run(actions: list[str], poses: list[object]) -> tuple[int, int]:
    """(longest run of blocked forward moves in a row, blocked forward moves in all)."""
    run = longest = total = 0
    for i in range(1, min(len(actions), len(poses))):
        blocked = actions[i - 1] == "move_forward" and poses[i] == poses[i - 1]
        run = run + 1 if blocked else 0
        longest = max(longest, run)
        total += blocked
    return longest, total


def longest_to_and_fro(actions: list[str]) -> int:
    """Longest run of turns in which each turns the other way from the one before."""
    run = longest = 0
    previous = ""
    for action in actions:
        if action in ("turn_left", "turn_right"):
            run = run + 1 if previous and action != previous else 1
            previous = action
        else:
            run, previous = 0, ""
        longest = max(longest, run)
    return longest


def moves_back(actions: list[str], poses: list[dict[str, float]]) -> int:
    """Forward moves that ended where the agent stood two (moving) forward moves before, to 1 cm."""
    places: list[tuple[float, float]] = []
    back = 0
    for i in range(1, min(len(actions), len(poses))):
        before = (round(poses[i - 1]["x_m"], 2), round(poses[i - 1]["y_m"], 2))
        after = (round(poses[i]["x_m"], 2), round(poses[i]["y_m"], 2))
        if actions[i - 1] != "move_forward" or after == before:
            continue
        back += len(places) >= 2 and places[-2] == after
        places.append(after)
    return back


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--min-run", type=int, default=20)
    parser.add_argument("--min-back", type=int, default=10)
    args = parser.parse_args()
    print(
        "| run | episodes | failures | episodes with a blocked run | of them failed | blocked moves in them"
        " | episodes with a to-and-fro run | of them failed"
        f" | episodes with >= {args.min_back} moves back | of them failed | moves back in all |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in args.runs:
        episodes = failures = stuck = stuck_failed = stuck_moves = dither = dither_failed = 0
        back_eps = back_failed = back_all = 0
        for result_path in sorted(run.glob("episodes/*/result.json")):
            result = json.loads(result_path.read_text())
            trajectory = json.loads((result_path.parent / "trajectory.json").read_text())
            longest, total = longest_blocked_run(trajectory["actions"], trajectory["poses"])
            episodes += 1
            failures += not result["success"]
            if longest >= args.min_run:
                stuck += 1
                stuck_failed += not result["success"]
                stuck_moves += total
            if longest_to_and_fro(trajectory["actions"]) >= args.min_run:
                dither += 1
                dither_failed += not result["success"]
            back = moves_back(trajectory["actions"], trajectory["poses"])
            back_all += back
            if back >= args.min_back:
                back_eps += 1
                back_failed += not result["success"]
        print(
            f"| {run} | {episodes} | {failures} | {stuck} | {stuck_failed} | {stuck_moves}"
            f" | {dither} | {dither_failed} | {back_eps} | {back_failed} | {back_all} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
