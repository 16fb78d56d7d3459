#!/usr/bin/env bash
# Prepare a fresh machine: a virtualenv built from the pinned requirements (reused while they are
# unchanged) and a redis-server. Source-safe: prints the venv's path on its last line.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${OBJNAV_VENV:-$ROOT/.venv}"
PYTHON="${OBJNAV_PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3

if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
  echo "objnav needs Python 3.11 (found $("$PYTHON" --version 2>&1)); set OBJNAV_PYTHON" >&2
  exit 1
fi

reqs_hash=$(cat "$ROOT/requirements.txt" "$ROOT/requirements-nodeps.txt" | sha256sum | cut -c1-16)
pkg_hash=$(sha256sum "$ROOT/pyproject.toml" | cut -c1-16)
marker="$VENV/.objnav-requirements"
if [ ! -x "$VENV/bin/python" ] || [ "$(cat "$marker" 2>/dev/null)" != "$reqs_hash" ]; then
  echo "[bootstrap] building $VENV from requirements.txt (several minutes on a fresh machine)" >&2
  rm -rf "$VENV"
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$ROOT/requirements.txt"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps -r "$ROOT/requirements-nodeps.txt"
  echo "$reqs_hash" > "$marker"
  rm -f "$VENV/.objnav-package"
fi
if [ "$(cat "$VENV/.objnav-package" 2>/dev/null)" != "$pkg_hash" ]; then
  "$VENV/bin/pip" install --quiet --disable-pip-version-check --no-deps -e "$ROOT"
  echo "$pkg_hash" > "$VENV/.objnav-package"
fi

if ! command -v redis-server >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "[bootstrap] installing redis-server with apt-get" >&2
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq redis-server >/dev/null
  else
    echo "objnav needs redis-server: run 'sudo apt-get install -y redis-server' (Debian/Ubuntu)" >&2
    echo "or point OBJNAV_REDIS_URL at a running Redis." >&2
    exit 1
  fi
fi
# The viewer's browser test drives Debian's chromium (Playwright cannot download a browser here).
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "[bootstrap] installing chromium with apt-get (the viewer's browser test)" >&2
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "[bootstrap] chromium is missing: the viewer's browser test will fail;" \
      "run 'sudo apt-get install -y chromium' (Debian/Ubuntu)" >&2
  fi
fi
echo "$VENV"
