"""Whether an in-process worker's models will import torch: only then is triton loaded first.

triton must be imported before the sim's EGL renderer in a process that may import torch
(:mod:`objnav.native`), and costs about 90 MB resident. With the detector and the scorer both on
onnxruntime (the default on a CPU: their exports are made in child processes) the worker never
imports torch, and so does not need triton either.
"""

from __future__ import annotations

from pathlib import Path

from objnav.contracts.orchestrator import DetectorKind
from objnav.devices import resolve_device


def detector_imports_torch(detector: DetectorKind) -> bool:
    if detector == DetectorKind.GROUND_TRUTH:
        return False
    from services.detector.core.runtime import Runtime, resolve_runtime
    from services.detector.settings import BackendKind, DetectorSettings

    settings = DetectorSettings()
    if settings.backend == BackendKind.GROUND_TRUTH:
        return False
    device = resolve_device(settings.device)
    return resolve_runtime(settings.runtime, settings.weights, device) != Runtime.ONNX


def scorer_imports_torch() -> bool:
    """True unless both scorer models run on onnxruntime (a non-mean-pooled embedding model runs
    on sentence-transformers, torch)."""
    from services.scorer.core.embedding import is_mean_pooled
    from services.scorer.models import packaged_minilm_path
    from services.scorer.runtime import Runtime, resolve_runtime
    from services.scorer.settings import PACKAGED_MINILM, ScorerSettings

    settings = ScorerSettings()
    try:
        runtime = resolve_runtime(settings.runtime, resolve_device(settings.device), settings.strategy)
    except ValueError:  # the scorer will report why it cannot load; nothing imports torch
        return False
    if runtime != Runtime.ONNX:
        return True
    if not settings.embedding_model:
        return False
    try:
        name = settings.embedding_model
        folder = packaged_minilm_path() if name == PACKAGED_MINILM else Path(name).expanduser()
    except FileNotFoundError:  # the scorer will report it missing; nothing imports torch
        return False
    return not (folder.is_dir() and is_mean_pooled(folder))


def worker_imports_torch(detector: DetectorKind) -> bool:
    return detector_imports_torch(detector) or scorer_imports_torch()
