"""What ``GET /v1/model`` and ``/readyz`` report about the backend."""

from __future__ import annotations

from objnav.contracts.detector import ModelInfo
from services.detector.core.backend import Backend
from services.detector.core.yolo import YoloBackend
from services.detector.settings import DetectorSettings


def model_info(backend: Backend, settings: DetectorSettings) -> ModelInfo:
    yolo = isinstance(backend, YoloBackend)
    return ModelInfo(
        backend=backend.kind,
        model=backend.model,
        loaded=backend.load_error is None,
        reason=backend.load_error,
        weights_path=str(settings.weights) if yolo else None,
        classes=backend.class_map(),
        confidence_threshold=settings.confidence_threshold if yolo else None,
        image_size_px=settings.image_size_px if yolo else None,
        device=backend.device if isinstance(backend, YoloBackend) else None,
    )
