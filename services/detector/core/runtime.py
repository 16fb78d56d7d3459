"""Which runtime runs YOLO weights: PyTorch, or onnxruntime on an ONNX export made once and cached.

On this project's CPU machine onnxruntime ran the shipped YOLOv8n at 0.48-0.72x PyTorch's time per
frame with the same detections (benchmarks/bench_detector.py), on a quiet machine and beside an
evaluation alike; on a GPU PyTorch stays (only onnxruntime's CPU build is installed). So ``auto``
means ONNX on CPU and PyTorch elsewhere. ``.pt`` weights are exported to ONNX once per
(weights content, image size) into a cache folder; ``.onnx`` weights always run on onnxruntime.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import shutil
import sys
import tempfile
from enum import StrEnum
from pathlib import Path

from objnav.child import run_module
from objnav.files import file_sha256

log = logging.getLogger("objnav.detector")
EXPORT_TIMEOUT_S = 600.0


class Runtime(StrEnum):
    AUTO = "auto"
    PYTORCH = "pytorch"
    ONNX = "onnx"


def onnxruntime_installed() -> bool:
    return importlib.util.find_spec("onnxruntime") is not None


def resolve_runtime(requested: Runtime, weights_path: Path, device: str) -> Runtime:
    """The runtime for these weights on this device (``device`` already resolved, e.g. 'cpu')."""
    if weights_path.suffix.lower() == ".onnx":
        return Runtime.ONNX
    if requested != Runtime.AUTO:
        return requested
    return Runtime.ONNX if device == "cpu" and onnxruntime_installed() else Runtime.PYTORCH


def export_onnx(weights: Path, out: Path, image_size_px: int) -> Path:
    """ONNX with dynamic batch and image axes, run by onnxruntime; class names travel in its
    metadata. ultralytics writes the export next to its input, so the input is copied into a
    scratch folder first: the weights' own folder may be read-only."""
    from services.detector.core.yolo import import_ultralytics, output_to_stderr

    ultralytics = import_ultralytics()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # ultralytics prints its export report on stdout, which carries a CLI's result.
    with output_to_stderr(), tempfile.TemporaryDirectory(dir=out.parent, prefix=".export-") as scratch:
        source = Path(scratch) / Path(weights).name
        shutil.copyfile(weights, source)
        model = ultralytics.YOLO(str(source))  # detection or segmentation: the checkpoint says
        exported = model.export(
            format="onnx", imgsz=image_size_px, dynamic=True, simplify=False, device="cpu"
        )
        os.replace(exported, out)  # atomic: a concurrent reader sees no file or the whole file
    return out


def export_in_child(
    weights: Path, out: Path, image_size_px: int, timeout_s: float = EXPORT_TIMEOUT_S
) -> Path:
    """:func:`export_onnx` in a child process: ultralytics and torch (about 0.5 GB) never enter
    the process that then runs the export on onnxruntime. Raises RuntimeError with the child's
    last output when the export fails."""
    run_module(
        "services.detector.core.runtime",
        [weights, out, image_size_px],
        what="the ONNX export",
        timeout_s=timeout_s,
        produced=out.is_file,
    )
    return out


def cached_onnx(weights: Path, digest: str, image_size_px: int, cache_dir: Path) -> Path:
    """The ONNX export of ``weights`` (sha256 ``digest``) at ``image_size_px``, made on first use."""
    out = Path(cache_dir) / f"{Path(weights).stem}-{digest[:16]}-{image_size_px}px.onnx"
    if out.is_file():
        return out
    log.info("detector: exporting %s to %s for onnxruntime (once, in a child process)", weights, out)
    return export_in_child(Path(weights).resolve(), out.resolve(), image_size_px)


def weights_for_runtime(
    weights: Path,
    requested: Runtime,
    device: str,
    image_size_px: int,
    cache_dir: Path | None,
    digest: str | None = None,
) -> tuple[Runtime, Path, str | None]:
    """(runtime, file it loads, note): for ONNX from ``.pt`` weights, the cached export (made now
    if missing). An export that fails falls back to PyTorch, and the note says why. ``digest``:
    the weights' sha256 if the caller has it already."""
    runtime = resolve_runtime(requested, weights, device)
    if runtime != Runtime.ONNX or weights.suffix.lower() == ".onnx":
        return runtime, weights, None
    folder = Path(cache_dir).expanduser() if cache_dir else weights.parent
    try:
        return runtime, cached_onnx(weights, digest or file_sha256(weights), image_size_px, folder), None
    except Exception as exc:  # export needs the onnx package and a writable cache folder
        note = (
            f"ONNX export of {weights} into {folder} failed ({type(exc).__name__}: {exc}); running on PyTorch"
        )
        log.warning("detector: %s", note)
        return Runtime.PYTORCH, weights, note


if __name__ == "__main__":  # python -m services.detector.core.runtime WEIGHTS OUT IMAGE_SIZE_PX
    export_onnx(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))
