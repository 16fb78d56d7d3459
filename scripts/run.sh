#!/usr/bin/env bash
# The main job on the embedded default, from a fresh machine: bootstrap, start every service
# locally (`objnav up`), run one episode, and print where its results are.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$(bash "$ROOT/scripts/bootstrap.sh" | tail -n 1)"
cd "$ROOT"
export PATH="$VENV/bin:$PATH"
objnav up
if objnav run --help >/dev/null 2>&1; then
  objnav run "$@"
else
  echo "(the orchestrator's episode runner is not built yet: the system is up, showing its status)"
  objnav status
fi
echo "services keep running; stop them with: $VENV/bin/objnav down"
