"""The large contract fuzz (issue 20): tests/fuzz with more examples per operation, and its tally
per service: requests sent, answers by status, failures by check, and the schema-valid requests
refused for a reason the OpenAPI documents cannot state (tests/fuzz NOT_IN_THE_DOCUMENT).

Target: 0 failures of any check (schemathesis ``--checks all``) over all six services.

    .venv/bin/python benchmarks/bench_fuzz.py [--examples 30]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

SERVICES = ("sim", "mapper", "detector", "scorer", "planner", "orchestrator")
ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=30, help="per operation and generation mode")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="objnav-fuzz-") as tally_dir:
        env = {**os.environ, "OBJNAV_FUZZ_EXAMPLES": str(args.examples), "OBJNAV_FUZZ_TALLY_DIR": tally_dir}
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "tests/fuzz/test_openapi_fuzz.py", "-q", "-p", "no:warnings",
             "-k", "fuzz_every_operation", "-o", "timeout=3600"],
            cwd=ROOT, env=env, capture_output=True, text=True,
        )
        wall_s = time.perf_counter() - start
        tallies = {s: Counter(json.loads((Path(tally_dir) / f"{s}.json").read_text())) for s in SERVICES
                   if (Path(tally_dir) / f"{s}.json").exists()}
    print("| service | requests | 2xx | 4xx | 5xx | failed checks | schema-valid refused, stated reason |")
    print("|---|---|---|---|---|---|---|")
    total: Counter[str] = Counter()
    for service, tally in tallies.items():
        total.update(tally)
        print(_row(service, tally))
    print(_row("**all**", total))
    print(f"({args.examples} examples per operation and mode; {wall_s:.0f} s; pytest exit {done.returncode})")
    if done.returncode:
        print(done.stdout[-6000:])


def _row(name: str, tally: Counter[str]) -> str:
    def by(prefix: str) -> int:
        return sum(n for k, n in tally.items() if k.startswith(prefix))

    failed = ", ".join(f"{k[7:]} {n}" for k, n in sorted(tally.items()) if k.startswith("failed ")) or "0"
    excused = ", ".join(f"{k[8:]} {n}" for k, n in sorted(tally.items()) if k.startswith("excused ")) or "-"
    return (
        f"| {name} | {tally['requests']} | {by('status 2')} | {by('status 4')} | {by('status 5')} | "
        f"{failed} | {excused} |"
    )


if __name__ == "__main__":
    main()
