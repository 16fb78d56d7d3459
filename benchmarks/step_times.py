"""Per-service step times of runs of the same episodes, side by side, episode by episode.

    .venv/bin/python benchmarks/step_times.py RUN_A RUN_B [RUN_C ...] [--service planner]

Each RUN is an ``objnav eval --out`` folder (its ``results.jsonl``: each episode's median time per
call of each service, ``timings_ms``). For the episodes present in every run, prints the chosen
service's median and the simulator's (the load on the machine shows in it) per episode, then per
run the median and mean of those per-episode medians, successes and the summed wall time. Runs on
a shared machine differ in load: compare a service against the simulator of the same run too.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any


def results_of(run: Path) -> dict[str, dict[str, Any]]:
    rows = (json.loads(line) for line in (run / "results.jsonl").read_text().splitlines() if line.strip())
    return {row["episode_key"]: row for row in rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--service", default="planner")
    args = parser.parse_args()
    runs = [results_of(run) for run in args.runs]
    keys = [key for key in runs[0] if all(key in run for run in runs)]
    if not keys:
        raise SystemExit("no episode in every run")
    service = args.service
    print(f"{len(keys)} episodes in every run; per episode: {service} / sim median ms, steps (S: success)")
    for key in keys:
        cells = [
            f"{run[key]['timings_ms'].get(service, float('nan')):7.1f} / {run[key]['timings_ms']['sim']:4.0f}"
            for run in runs
        ]
        steps = " ".join(f"{run[key]['steps']}{'S' if run[key]['success'] else 'F'}" for run in runs)
        print(f"{key:70.70s} {' | '.join(cells)}  {steps}")
    for path, run in zip(args.runs, runs, strict=True):
        own = [run[key]["timings_ms"].get(service, float("nan")) for key in keys]
        sim = [run[key]["timings_ms"]["sim"] for key in keys]
        print(
            f"{path}: {service} median of episode medians {statistics.median(own):.1f} ms, "
            f"mean {statistics.mean(own):.1f}; "
            f"sim median {statistics.median(sim):.1f} ms; successes {sum(run[k]['success'] for k in keys)}; "
            f"wall {sum(run[k]['wall_time_s'] for k in keys):.0f} s"
        )


if __name__ == "__main__":
    main()
