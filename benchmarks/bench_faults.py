"""Fault tally (issue 20): per target (each service, and Redis), N episodes on the system that
`objnav up` starts, each with its target killed mid-episode (kill -9 of the service's process
group; Redis: SIGTERM, a restart with its append-only file) and `objnav up` run again at once.
The orchestrator target: N runs of two episodes posted to the orchestrator service (`POST
/v1/runs`), the orchestrator killed (kill -9) while the second episode is under way and `objnav
up` run again; a trial counts when the run ends by itself with both episodes recorded once, the
first as it was before the kill. Prints, per target, how many trials finished as navigation
outcomes (success or failure, no system failure), their median wall time and any failure reasons.

Target: 10 of 10 per target.

    .venv/bin/python benchmarks/bench_faults.py [--trials 10] [--max-steps 12] [--kill-at 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from objnav.testing import UpStack
from services.orchestrator.fault_trials import (
    FAULT_TARGETS,
    ORCHESTRATOR,
    run_orchestrator_trial,
    run_trial,
    trial_spec,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--max-steps", type=int, default=12)
    parser.add_argument("--kill-at", type=int, default=3)
    parser.add_argument("--targets", default=",".join((*FAULT_TARGETS, ORCHESTRATOR)))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="objnav-faults-") as run_dir:
        stack = UpStack(Path(run_dir))
        stack.up()
        print("| target | finished | episode wall s (median) | failure reasons |")
        print("|---|---|---|---|")
        try:
            for target in args.targets.split(","):
                finished, walls, reasons = 0, [], []
                for trial_no in range(args.trials):
                    start = time.perf_counter()
                    if target == ORCHESTRATOR:
                        run = run_orchestrator_trial(stack, trial_no, args.max_steps, args.kill_at)
                        ok, why = run.finished, run.reason()
                    else:
                        trial = run_trial(stack, target, trial_spec(trial_no, args.max_steps), args.kill_at)
                        ok = trial.finished
                        why = trial.restart_error or trial.result.failure_reason or "not killed"
                    walls.append(time.perf_counter() - start)
                    finished += ok
                    if not ok:
                        reasons.append(why)
                shown = "; ".join(sorted(set(reasons)))[:300] or "-"
                print(
                    f"| {target} | {finished}/{args.trials} | {statistics.median(walls):.1f} | {shown} |",
                    flush=True,
                )
        finally:
            stack.down()


if __name__ == "__main__":
    main()
