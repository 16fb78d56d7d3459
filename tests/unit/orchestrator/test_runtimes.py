"""An in-process worker loads triton (before EGL) only when one of its models will import torch."""

from __future__ import annotations

from pathlib import Path

import pytest

from objnav.contracts.orchestrator import DetectorKind
from services.orchestrator.runtimes import detector_imports_torch, scorer_imports_torch, worker_imports_torch


@pytest.fixture(autouse=True)
def cpu_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OBJNAV_DETECTOR_DEVICE", "cpu")
    monkeypatch.setenv("OBJNAV_SCORER_DEVICE", "cpu")


def test_defaults_on_a_cpu_import_no_torch() -> None:
    assert not detector_imports_torch(DetectorKind.YOLO)
    assert not scorer_imports_torch()
    assert not worker_imports_torch(DetectorKind.YOLO)


def test_a_torch_runtime_anywhere_means_torch(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OBJNAV_SCORER_RUNTIME", "torch")
    assert scorer_imports_torch() and worker_imports_torch(DetectorKind.GROUND_TRUTH)
    monkeypatch.delenv("OBJNAV_SCORER_RUNTIME")
    monkeypatch.setenv("OBJNAV_DETECTOR_RUNTIME", "pytorch")
    assert detector_imports_torch(DetectorKind.YOLO)
    assert not detector_imports_torch(DetectorKind.GROUND_TRUTH)  # the semantic mask needs no model


def test_an_embedding_model_onnx_cannot_run_means_torch(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("OBJNAV_SCORER_EMBEDDING_MODEL", str(tmp_path))  # no mean-pooled model there
    assert scorer_imports_torch()
    monkeypatch.setenv("OBJNAV_SCORER_EMBEDDING_MODEL", "")
    assert not scorer_imports_torch()
