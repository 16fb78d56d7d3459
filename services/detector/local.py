"""In-process detector client: the methods and return types of
:class:`objnav.clients.detector.DetectorClient`, with no HTTP and no Redis cache.

Frames come from any :class:`~services.detector.runner.FrameSource` (an
:class:`objnav.store.Store`, or an in-memory one); detections are cached in a
dict that lives as long as the client. The orchestrator's fast path and the
benchmark's baseline.
"""

from __future__ import annotations

from objnav.contracts.detector import DetectResponse
from services.detector.backends import make_backend
from services.detector.cache import MemoryDetectionCache
from services.detector.core.backend import Backend
from services.detector.runner import DetectionRunner, FrameSource
from services.detector.settings import DetectorSettings


class LocalDetectorClient:
    def __init__(self, backend: Backend, frames: FrameSource, settings: DetectorSettings) -> None:
        self.backend = backend
        self.cache = MemoryDetectionCache()
        self.runner = DetectionRunner(
            backend, frames, self.cache, settings.max_image_pixels, settings.max_batch
        )

    @classmethod
    def from_settings(cls, settings: DetectorSettings, frames: FrameSource) -> LocalDetectorClient:
        """Build and load the configured backend (raises WeightsError when the weights are unusable)."""
        backend = make_backend(settings)
        backend.load()
        return cls(backend, frames, settings)

    def detect(self, frame_key: str) -> DetectResponse:
        return self.runner.detect(frame_key)

    def detect_batch(self, frame_keys: list[str]) -> list[DetectResponse]:
        return self.runner.detect_batch(frame_keys)

    def detect_image(self, image: bytes, content_type: str = "image/png") -> DetectResponse:
        return self.runner.detect_image(image, content_type.split(";")[0].strip().lower())
