"""Building the ``objnav`` command line imports no heavy library: every service starts through it.

``objnav serve mapper`` parses its arguments with the parser every service's ``register`` adds
to; a module-level import there (the sim audit's scipy, trimesh and sim core cost each service
about 65 MB resident) would land in every process of the system. Checked in a fresh interpreter.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
HEAVY = ("scipy", "trimesh", "shapely", "networkx", "cv2", "torch", "transformers", "onnxruntime", "pybullet")


def test_building_the_parser_imports_no_heavy_library() -> None:
    code = (
        "import json, sys\nfrom objnav.cli import build_parser\nparser = build_parser()\n"
        "parser.parse_args(['sim', 'audit', '--scenes', 'procgen:1'])\n"
        f"print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=str(ROOT), env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []
