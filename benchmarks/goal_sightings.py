"""How often each episode's detector saw the goal category, by how the episode ended.

    .venv/bin/python benchmarks/goal_sightings.py RUN_DIR [--max-steps 500] [--write FILE.jsonl]

RUN_DIR is an ``objnav eval --out`` folder with its per-episode folders (``episodes/*/``, each with
``result.json`` and ``trajectory.json``). For every episode: the number of frames in which the goal
category was detected, and the confidence of the first such detection. A stop far from the goal
after a single sighting is the signature of a false detection; this is the evidence behind the
orchestrator's ``goal_min_frames`` (docs/orchestrator.md). ``--write`` keeps the per-episode rows.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.contracts.orchestrator import RunRequest
from services.orchestrator.core.summary import OUTCOMES, outcome, policy_label


def sightings(episode_dir: Path, max_steps: int) -> dict[str, Any]:
    result = json.loads((episode_dir / "result.json").read_text())
    trajectory = json.loads((episode_dir / "trajectory.json").read_text())
    goal = result["goal"]
    seen = [
        (step, d["confidence"])
        for step, key in enumerate(trajectory["frame_keys"])
        for d in trajectory["detections"].get(key, [])
        if d["category"] == goal
    ]
    return {
        "episode_key": result["episode_key"],
        "setting": policy_label(result),
        "outcome": outcome(result, max_steps),
        "frames_with_goal": len({step for step, _ in seen}),
        "first_confidence": round(seen[0][1], 3) if seen else None,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--max-steps", type=int, default=RunRequest.model_fields["max_steps"].default)
    parser.add_argument("--write", type=Path, default=None, help="write the per-episode rows (JSON lines)")
    args = parser.parse_args()
    dirs = sorted(p for p in (args.run / "episodes").glob("*") if (p / "trajectory.json").is_file())
    if not dirs:
        print(f"no episode folder with a trajectory under {args.run}/episodes", file=sys.stderr)
        return 1
    rows = [sightings(d, args.max_steps) for d in dirs]
    if args.write:
        args.write.write_text("".join(json.dumps(r) + "\n" for r in rows))
    counts: Counter[tuple[str, str]] = Counter()
    for row in rows:
        n = row["frames_with_goal"]
        counts[row["outcome"], "never" if n == 0 else "1 frame" if n == 1 else ">= 2 frames"] += 1
    print(f"{len(rows)} episodes of {args.run}: frames in which the goal category was detected\n")
    print("| how the episode ended | episodes | never | 1 frame | >= 2 frames |")
    print("|---|---|---|---|---|")
    for name in [o for o in OUTCOMES if any(k[0] == o for k in counts)]:
        cells = [counts[name, k] for k in ("never", "1 frame", ">= 2 frames")]
        print(f"| {name} | {sum(cells)} | " + " | ".join(str(c) for c in cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
