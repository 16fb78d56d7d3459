"""An in-process worker with the yolo detector and the language model never imports torch.

Both run on onnxruntime by default on a CPU (their ONNX exports are made once, in child
processes); importing this venv's CUDA torch would cost the worker about 0.5 GB
(benchmarks/bench_memory.py). Run in a fresh interpreter: the test process itself imports torch.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

_CHILD = """
import json, sys
from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, Policy
from services.orchestrator.episode import EpisodeRunner
from services.orchestrator.wiring import local_ports
spec = EpisodeSpec(scene="procgen:100000", goal="bed", policy=Policy.LLM_FRONTIER, detector=DetectorKind.YOLO,
                   max_steps=8)
with local_ports(DetectorKind.YOLO) as wired:
    result, trajectory = EpisodeRunner(wired.ports).run(spec)
scored = [f for d in trajectory.decisions for f in d["frontiers"] if f.get("score") is not None]
print(json.dumps({"steps": result.steps, "failure": result.failure_reason, "scored": len(scored),
                  "loaded": sorted(m for m in ("torch", "transformers", "ultralytics", "triton")
                                   if m in sys.modules)}))
"""


@pytest.mark.slow
def test_in_process_worker_scores_and_detects_without_torch() -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("OBJNAV_")}
    done = subprocess.run(
        [sys.executable, "-c", _CHILD], cwd=str(ROOT), env={**env, "PYTHONPATH": str(ROOT)},
        capture_output=True, text=True, timeout=600, check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["failure"] is None and 0 < out["steps"] <= 8
    assert out["scored"] > 0, "the language model scored no frontier"
    assert out["loaded"] == []
