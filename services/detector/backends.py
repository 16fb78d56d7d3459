"""Build the configured backend from settings."""

from __future__ import annotations

from services.detector.core.backend import Backend
from services.detector.core.ground_truth import GroundTruthBackend
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
from services.detector.settings import BackendKind, DetectorSettings


def make_backend(settings: DetectorSettings) -> Backend:
    """An unloaded backend; call ``load()`` (it may raise WeightsError)."""
    aliases = build_aliases(settings.category_aliases)
    if settings.backend == BackendKind.GROUND_TRUTH:
        return GroundTruthBackend(aliases, min_pixels=settings.ground_truth_min_pixels, masks=settings.masks)
    return YoloBackend(
        settings.weights,
        aliases,
        confidence_threshold=settings.confidence_threshold,
        image_size_px=settings.image_size_px,
        device=settings.device,
        iou_threshold=settings.iou_threshold,
        runtime=settings.runtime,
        onnx_cache_dir=settings.onnx_cache_dir,
        onnx_spinning=settings.onnx_spinning,
        task=settings.task,
        masks=settings.masks,
    )
