"""Settings of the detector service (env prefix ``OBJNAV_DETECTOR_``)."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import ClassVar

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from objnav.contracts.detector import DEFAULT_MAX_BATCH
from objnav.settings import ServiceName, ServiceSettings
from services.detector.core.runtime import Runtime
from services.detector.core.yolo import Task

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "yolov8n-objnav.pt"
"""The shipped weights, trained on the embedded world (see weights/PROVENANCE.md). Shipped as
PyTorch; on CPU the default runtime (``auto``) runs their ONNX export, made once into
``ONNX_CACHE_DIR`` (same detections, 0.56-0.72x the time here: benchmarks/bench_detector.py)."""
ONNX_CACHE_DIR = Path("~/.cache/objnav/detector")
"""Beside the scorer's converted models: writable for a user install, not inside the package."""

DEFAULT_CONFIDENCE = 0.25
"""Chosen on the validation frames (docs/detector.md). The thesis's 0.9 was for COCO yolov8x;
this small model trained on rendered frames loses most of its recall at 0.9."""

DEFAULT_IMAGE_SIZE_PX = 320
"""The size the shipped weights were trained at."""


class BackendKind(StrEnum):
    YOLO = "yolo"
    GROUND_TRUTH = "ground-truth"


class DetectorSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.DETECTOR
    model_config = SettingsConfigDict(env_prefix="OBJNAV_DETECTOR_", extra="ignore")

    backend: BackendKind = Field(
        BackendKind.YOLO, description="'yolo' (weights from a path) or 'ground-truth' (semantic mask)."
    )
    weights: Path = Field(DEFAULT_WEIGHTS, description="YOLO .pt or .onnx weights (the yolo backend).")
    confidence_threshold: float = Field(DEFAULT_CONFIDENCE, ge=0.0, le=1.0, description="Minimum confidence.")
    iou_threshold: float = Field(0.7, gt=0.0, le=1.0, description="Non-maximum suppression IoU.")
    image_size_px: int = Field(
        DEFAULT_IMAGE_SIZE_PX, ge=32, le=4096, multiple_of=32, description="Inference size (long side)."
    )
    device: str = Field("auto", description="'auto' (cuda:0 if available, else cpu), 'cpu', 'cuda:0', ...")
    runtime: Runtime = Field(
        Runtime.AUTO,
        description="'auto' (onnxruntime on CPU, PyTorch on GPU), 'pytorch' or 'onnx'; .onnx weights "
        "always run on onnxruntime.",
    )
    onnx_spinning: bool = Field(
        False,
        description="Let onnxruntime's threads busy-wait for work after each frame (its own default): "
        "a little less latency on a machine with idle cores; off, they leave the CPU to the sim's "
        "renderer and the mapper.",
    )
    onnx_cache_dir: Path = Field(
        ONNX_CACHE_DIR, description="Where ONNX exports of .pt weights are kept (one per weights and size)."
    )
    max_image_pixels: int = Field(
        4096 * 4096, gt=0, description="Largest image (width x height) accepted; more is a 413."
    )
    max_batch: int = Field(
        DEFAULT_MAX_BATCH, ge=1, le=1024, description="Most frame keys in one batch request."
    )
    category_aliases: dict[str, str] = Field(
        default_factory=dict,
        description="Class name -> objnav category, over the built-in table ('' drops a class); "
        'JSON in the env, e.g. {"sofa": "couch", "person": ""}.',
    )
    masks: bool = Field(
        True,
        description="Detections carry instance masks when the backend has them (ground truth: the "
        "semantic image's visible pixels; yolo: segmentation weights). False: boxes only.",
    )
    task: Task = Field(
        Task.AUTO,
        description="What the yolo weights must be: 'auto' (what they are), 'detect' (boxes) or "
        "'segment' (instance masks); other weights are refused at load, by name.",
    )
    ground_truth_min_pixels: int = Field(
        1, ge=1, description="The ground-truth backend reports instances covering at least this many pixels."
    )
