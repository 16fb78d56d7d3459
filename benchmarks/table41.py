"""The thesis's Table 4.1 (Gibson column) beside objnav's figures from finished evaluation runs.

    .venv/bin/python benchmarks/table41.py RUN_DIR[=NAME] [RUN_DIR[=NAME] ...] [--all] [--max-steps 500]
                                           [--reference llm-frontier]

Each RUN_DIR holds the ``results.jsonl`` that ``objnav eval`` (or ``objnav eval --report`` on a
run still going) writes. By default only the episodes that *every* setting (policy, detector) has
finished are counted, so a run that is still going compares like with like. ``--all`` counts
every finished episode instead. The thesis's numbers are those in ../shared/PROTOCOL.md.
A second table says how each setting's episodes ended (success, a stop outside the success
region, the step limit with or without having seen the goal). A third compares every setting with
``--reference`` (default llm-frontier) episode by episode: the exact McNemar test on success and a
bootstrap interval on the SPL difference (services/orchestrator/core/paired.py).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.contracts.orchestrator import RunRequest
from services.orchestrator.core.paired import compare, episode_of, format_paired
from services.orchestrator.core.summary import (
    RUN_NAME,
    format_outcomes,
    format_table,
    outcomes,
    policy_label,
    summarise,
)

THESIS_GIBSON = {  # (SR, SPL, DTG m): Table 4.1's Random walking, Frontier based, Random sample
    # on map, the Random RGB ablation and the thesis's method
    "random-walk": (0.030, 0.030, 2.580),
    "nearest-frontier": (0.417, 0.214, 2.634),
    "random-map-sample": (0.544, 0.288, 1.918),
    "random-rgb": (0.549, 0.102, 2.097),
    "llm-frontier": (0.784, 0.393, 0.750),
}


def load(run_dirs: list[str]) -> list[dict[str, Any]]:
    """Records of each ``RUN_DIR`` or ``RUN_DIR=NAME``; NAME tells a run's settings apart from another
    run of the same policy and detector (its rows show as ``<policy> [NAME]``, summary.policy_label)."""
    records = []
    for given in run_dirs:
        folder, _, name = given.partition("=")
        path = Path(folder) / "results.jsonl"
        for line in path.read_text().splitlines():
            if line.strip():
                record = json.loads(line)
                if name:
                    record[RUN_NAME] = name
                records.append(record)
    return records


def common_episodes(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records of the episodes every setting has finished."""
    by_setting: dict[str, set[tuple[str, str, str]]] = defaultdict(set)
    for record in records:
        by_setting[policy_label(record)].add(episode_of(record))
    shared = set.intersection(*by_setting.values()) if by_setting else set()
    return [r for r in records if episode_of(r) in shared]


def side_by_side(summary: dict[str, Any], houses: int) -> str:
    lines = [
        "| method | episodes | houses | SR | SPL | DTG (m) | thesis SR | thesis SPL | thesis DTG (m) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, cells in summary.items():
        cell = cells["all"]
        policy = label.split(" (")[0]
        thesis = THESIS_GIBSON.get(policy) if "(" not in label else None
        ours = f"{cell.success_rate:.3f} | {cell.spl:.3f} | {cell.dtg_m:.3f}"
        theirs = " | ".join(f"{v:.3f}" for v in thesis) if thesis else "- | - | -"
        lines.append(f"| {label} | {cell.episodes} | {houses} | {ours} | {theirs} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="RUN_DIR or RUN_DIR=NAME (NAME: a label for its settings)")
    parser.add_argument("--all", action="store_true", help="every finished episode, not only shared ones")
    parser.add_argument(
        "--max-steps",
        type=int,
        default=RunRequest.model_fields["max_steps"].default,
        help="the runs' step limit (default: objnav eval's, PROTOCOL.md's 500)",
    )
    parser.add_argument(
        "--reference",
        default="llm-frontier",
        help="the setting the others are compared with, episode by episode",
    )
    args = parser.parse_args()
    records = load(args.runs)
    counted = records if args.all else common_episodes(records)
    if not counted:
        print("no episode finished by every setting yet", file=sys.stderr)
        return 1
    summary = summarise(counted)
    houses = len({r["scene"] for r in counted})
    scope = "every finished episode" if args.all else "episodes finished by every setting"
    print(f"{len(counted)} records, {scope}; {houses} houses\n")
    print(side_by_side(summary, houses))
    print()
    print(format_table(summary))
    print("How the episodes ended:\n")
    print(format_outcomes(outcomes(counted, args.max_steps)))
    try:
        paired = compare(counted, args.reference)
    except ValueError as exc:
        print(f"\nno paired comparison: {exc}", file=sys.stderr)
        return 0
    print("\nEpisode by episode (exact McNemar test on success; SPL difference, bootstrap 95% CI):\n")
    print(format_paired(paired))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
