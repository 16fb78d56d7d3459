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
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.contracts.orchestrator import RunRequest
from services.orchestrator.run_tables import format_sightings, sightings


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
    print(f"{len(rows)} episodes of {args.run}: frames in which the goal category was detected\n")
    print(format_sightings(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
