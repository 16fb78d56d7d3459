"""Do two runs of the same episodes take the same actions, episode by episode?

    .venv/bin/python benchmarks/same_actions.py RUN_A RUN_B

Each RUN is an ``objnav eval --out`` folder with its per-episode folders (``episodes/*/``, each
with ``trajectory.json``). Episodes are matched by folder name (scene, goal, file id, policy,
detector); for each pair present in both, the action lists are compared, and the first step where
they differ is printed. Exit status 0 when every common episode is the same, 1 otherwise (2: no
common episode). The check behind "the same code, the same episodes, the same actions": a run in
another order, in parts, with another worker count or through the services instead of in process.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def actions_of(run: Path) -> dict[str, list[str]]:
    return {
        p.parent.name: json.loads(p.read_text())["actions"]
        for p in sorted((run / "episodes").glob("*/trajectory.json"))
    }


def first_difference(a: list[str], b: list[str]) -> int:
    return next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), min(len(a), len(b)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_a", type=Path)
    parser.add_argument("run_b", type=Path)
    args = parser.parse_args()
    a, b = actions_of(args.run_a), actions_of(args.run_b)
    common = sorted(set(a) & set(b))
    if not common:
        print(f"no episode is in both {args.run_a} and {args.run_b}", file=sys.stderr)
        return 2
    differ = [k for k in common if a[k] != b[k]]
    same = len(common) - len(differ)
    print(f"{len(common)} episodes in both: {same} the same action for action, {len(differ)} differ")
    for k in differ:
        step = first_difference(a[k], b[k])
        print(f"  {k}: first different action at step {step} ({len(a[k])} vs {len(b[k])} steps)")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
