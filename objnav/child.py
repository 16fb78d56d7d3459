"""Running one of this project's modules in a child Python process, the same way everywhere.

Work that would leave a large, long-lived footprint in the process that asked for it (the
detector's ONNX export imports ultralytics and torch, the scorer's GGUF conversion holds a model
three times over, the simulator's renderer holds a GL context) runs as
``python -m <module> ARGS...`` with the project root as working directory, which ``-m`` puts
first on the child's ``sys.path``: the child imports this checkout's code, whatever the
environment it inherits."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
OUTPUT_TAIL_LINES = 3


def module_command(module: str, args: Sequence[object] = ()) -> list[str]:
    """``[python, -m, module, *args]`` with this interpreter; run it with ``cwd=PROJECT_ROOT``."""
    return [sys.executable, "-m", module, *(str(a) for a in args)]


def run_module(
    module: str,
    args: Sequence[object],
    *,
    what: str,
    timeout_s: float,
    produced: Callable[[], bool],
    error: Callable[[str], Exception] = RuntimeError,
) -> None:
    """Run ``python -m module args`` to completion. Raises ``error(message)`` naming ``what``
    when it runs past ``timeout_s``, exits non-zero, or leaves ``produced()`` false (the message
    then ends with the child's last lines of output)."""
    try:
        done = subprocess.run(
            module_command(module, args),
            cwd=str(PROJECT_ROOT),
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise error(f"{what} took longer than {timeout_s:g} s") from None
    if done.returncode != 0 or not produced():
        tail = (done.stderr or done.stdout or "").strip().splitlines()[-OUTPUT_TAIL_LINES:]
        raise error(f"{what} failed (exit {done.returncode}): {' | '.join(tail)}")
