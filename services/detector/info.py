"""What ``GET /v1/model`` and ``/readyz`` report about the backend."""

from __future__ import annotations

from objnav.contracts.detector import ModelInfo
from services.detector.core.backend import Backend
from services.detector.core.yolo import YoloBackend
from services.detector.settings import DetectorSettings


def model_info(backend: Backend, settings: DetectorSettings) -> ModelInfo:
    info = ModelInfo(
        backend=backend.kind,
        model=backend.model,
        loaded=backend.load_error is None,
        reason=backend.load_error,
        classes=backend.class_map(),
        masks=bool(
            backend.has_masks if isinstance(backend, YoloBackend) else getattr(backend, "masks", False)
        ),
    )
    if not isinstance(backend, YoloBackend):
        return info
    loaded_from = backend.runtime_weights_path
    return info.model_copy(
        update={
            "weights_path": str(settings.weights),
            "confidence_threshold": settings.confidence_threshold,
            "image_size_px": settings.image_size_px,
            "device": backend.device,
            "task": backend.task,
            "runtime": backend.runtime.value if backend.runtime else None,
            "runtime_weights_path": str(loaded_from) if loaded_from else None,
            "runtime_note": backend.runtime_note,
        }
    )
