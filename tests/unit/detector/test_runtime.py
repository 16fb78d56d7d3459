"""Which runtime runs YOLO weights, and the ONNX export made once per weights and image size."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objnav.files import file_sha256
from services.detector.core import runtime as runtime_module
from services.detector.core.backend import FrameData
from services.detector.core.runtime import Runtime, cached_onnx, resolve_runtime
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
from tests.unit.detector.synthetic import SIDE_PX, draw

HELD_OUT = 5000


def test_auto_is_onnx_on_cpu_and_pytorch_on_a_gpu() -> None:
    pt, onnx = Path("w.pt"), Path("w.onnx")
    assert resolve_runtime(Runtime.AUTO, pt, "cpu") == Runtime.ONNX
    assert resolve_runtime(Runtime.AUTO, pt, "cuda:0") == Runtime.PYTORCH
    assert resolve_runtime(Runtime.PYTORCH, pt, "cpu") == Runtime.PYTORCH
    assert resolve_runtime(Runtime.PYTORCH, onnx, "cpu") == Runtime.ONNX  # an .onnx file has no choice


def test_auto_is_pytorch_without_onnxruntime(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(runtime_module, "onnxruntime_installed", lambda: False)
    assert resolve_runtime(Runtime.AUTO, Path("w.pt"), "cpu") == Runtime.PYTORCH


def _backend(weights: Path, runtime: Runtime, cache: Path) -> YoloBackend:
    b = YoloBackend(
        weights, build_aliases(), 0.25, SIDE_PX, device="cpu", runtime=runtime, onnx_cache_dir=cache
    )
    b.load()
    return b


@pytest.mark.slow
def test_onnx_runtime_exports_once_and_detects_like_pytorch(tiny_weights: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    onnx = _backend(tiny_weights, Runtime.ONNX, cache)
    assert onnx.runtime == Runtime.ONNX and onnx.runtime_note is None
    exported = onnx.runtime_weights_path
    assert exported is not None and exported.parent == cache and exported.suffix == ".onnx"
    assert [p.name for p in cache.iterdir()] == [exported.name]  # no scratch folder left behind
    made_at = exported.stat().st_mtime_ns
    again = _backend(tiny_weights, Runtime.AUTO, cache)
    assert again.runtime_weights_path == exported and exported.stat().st_mtime_ns == made_at
    torch = _backend(tiny_weights, Runtime.PYTORCH, cache)
    assert torch.cache_id != onnx.cache_id  # detections of the two are cached apart
    frames = [FrameData(rgb=draw(i, HELD_OUT)[0]) for i in range(6)]
    for a, b in zip(torch.detect_batch(frames), onnx.detect_batch(frames), strict=True):
        assert [d.category for d in a] == [d.category for d in b]
        for da, db in zip(a, b, strict=True):
            assert abs(da.confidence - db.confidence) < 0.02
            np.testing.assert_allclose(da.box_xyxy_px, db.box_xyxy_px, atol=1.5)


@pytest.mark.slow
def test_a_failed_export_falls_back_to_pytorch_and_says_why(
    tiny_weights: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(weights: Path, out: Path, image_size_px: int) -> Path:
        raise ModuleNotFoundError("No module named 'onnx'")

    monkeypatch.setattr(runtime_module, "export_in_child", broken)
    b = _backend(tiny_weights, Runtime.ONNX, tmp_path / "cache")
    assert b.load_error is None and b.runtime == Runtime.PYTORCH
    assert b.runtime_note is not None and "onnx" in b.runtime_note and str(tiny_weights) in b.runtime_note
    assert b.detect_batch([FrameData(rgb=draw(0, HELD_OUT)[0])]) is not None


def test_the_export_is_named_by_content_and_size(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    weights = tmp_path / "w.pt"
    weights.write_bytes(b"first")
    calls: list[Path] = []

    def fake(src: Path, out: Path, image_size_px: int) -> Path:
        calls.append(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(b"onnx")
        return out

    monkeypatch.setattr(runtime_module, "export_in_child", fake)
    a = cached_onnx(weights, file_sha256(weights), 320, tmp_path / "c")
    assert cached_onnx(weights, file_sha256(weights), 320, tmp_path / "c") == a and len(calls) == 1
    assert cached_onnx(weights, file_sha256(weights), 640, tmp_path / "c") != a
    weights.write_bytes(b"retrained")
    assert cached_onnx(weights, file_sha256(weights), 320, tmp_path / "c") != a and len(calls) == 3
