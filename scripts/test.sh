#!/usr/bin/env bash
# The whole test suite, from a fresh machine: bootstrap, lint, type-check, tests (real Redis, real services).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$(bash "$ROOT/scripts/bootstrap.sh" | tail -n 1)"
cd "$ROOT"
echo "[test] ruff"
"$VENV/bin/ruff" check objnav services tests benchmarks
echo "[test] mypy (objnav/ and services/, strict: see [tool.mypy] in pyproject.toml)"
"$VENV/bin/mypy"
echo "[test] pytest"
PATH="$VENV/bin:$PATH" "$VENV/bin/python" -m pytest "$@"
