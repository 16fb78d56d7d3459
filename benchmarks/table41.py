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
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.contracts.orchestrator import RunRequest
from services.orchestrator.core.paired import compare, format_paired
from services.orchestrator.core.summary import (
    format_outcomes,
    format_stop_reasons,
    format_table,
    outcomes,
    stop_reasons,
    summarise,
)
from services.orchestrator.run_tables import common_episodes, load_runs, side_by_side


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
    try:
        records = load_runs(args.runs)
    except FileNotFoundError as exc:
        print(f"table41: {exc}", file=sys.stderr)
        return 2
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
    print("Why they stopped (stop_reason; goals dropped on approach):\n")
    print(format_stop_reasons(stop_reasons(counted)))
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
