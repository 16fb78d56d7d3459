"""The detection pipeline shared by the HTTP app and the in-process client.

Read frames, look each up in the cache, detect the misses in one batch, cache,
answer. A frame is never detected twice: concurrent requests for the same
(model, frame) wait on one per-key lock and the second finds the cached result.
(Across replicas two processes may still race on one frame; both would then
write the same result.) Every frame of a batch is read and checked before any
detection runs, so a bad key in a batch leaves the cache unchanged.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from typing import Any, Protocol

import numpy as np

from objnav import keys
from objnav.contracts.detector import DetectorError, DetectResponse
from objnav.contracts.frames import CHANNEL_SPECS, Channel
from objnav.errors import ObjnavError
from services.detector.cache import DetectionCache, detections_key
from services.detector.core.backend import Backend, FrameData
from services.detector.core.images import check_size, decode_image


class FrameSource(Protocol):
    """Where frames come from (:class:`objnav.store.Store` is one)."""

    def get_frame(self, frame_key: str, channels: Sequence[str], specs: Any = None) -> dict[str, Any]: ...

    def get_frame_meta(self, frame_key: str) -> dict[str, Any]: ...


class _KeyLocks:
    """One lock per cache key, dropped when nobody holds or waits on it."""

    def __init__(self) -> None:
        self._guard = threading.Lock()
        self._locks: dict[str, tuple[threading.Lock, int]] = {}

    @contextmanager
    def hold(self, key: str) -> Iterator[None]:
        with self._guard:
            lock, users = self._locks.get(key, (threading.Lock(), 0))
            self._locks[key] = (lock, users + 1)
        try:
            with lock:
                yield
        finally:
            with self._guard:
                lock, users = self._locks[key]
                if users <= 1:
                    del self._locks[key]
                else:
                    self._locks[key] = (lock, users - 1)


class DetectionRunner:
    def __init__(
        self, backend: Backend, frames: FrameSource, cache: DetectionCache, max_image_pixels: int,
        max_batch: int,
    ) -> None:
        self.backend = backend
        self.frames = frames
        self.cache = cache
        self.max_image_pixels = max_image_pixels
        self.max_batch = max_batch
        self._locks = _KeyLocks()

    def ensure_loaded(self) -> None:
        reason = self.backend.load_error
        if reason is not None:
            raise ObjnavError(DetectorError.MODEL_NOT_LOADED, f"detector not ready: {reason}")

    # -- frames in Redis -----------------------------------------------------
    def detect(self, frame_key: str) -> DetectResponse:
        return self.detect_batch([frame_key])[0]

    def detect_batch(self, frame_keys: Sequence[str]) -> list[DetectResponse]:
        if not frame_keys:
            raise ObjnavError(DetectorError.EMPTY_IMAGE, "no frame keys given")
        if len(frame_keys) > self.max_batch:
            raise ObjnavError(
                DetectorError.TOO_MANY_FRAMES,
                f"{len(frame_keys)} frames in one batch; the limit is {self.max_batch}",
                max_batch=self.max_batch,
            )
        self.ensure_loaded()
        canonical = [keys.frame(keys.frame_id_of(k)) for k in frame_keys]
        unique = list(dict.fromkeys(canonical))
        cache_keys = {k: detections_key(self.backend.cache_id, k) for k in unique}
        results: dict[str, DetectResponse] = {}
        with ExitStack() as stack:
            for frame_key in sorted(unique):  # sorted: two batches never wait on each other
                stack.enter_context(self._locks.hold(cache_keys[frame_key]))
            missing = []
            for frame_key in unique:
                hit = self.cache.get(cache_keys[frame_key])
                if hit is not None:
                    results[frame_key] = hit.model_copy(update={"cached": True})
                else:
                    missing.append(frame_key)
            if missing:
                frames = [self._read_frame(k) for k in missing]  # all checked before any detection
                detected = self.backend.detect_batch(frames)
                for frame_key, frame, detections in zip(missing, frames, detected, strict=True):
                    height_px, width_px = frame.size_hw_px
                    response = DetectResponse(
                        frame_key=frame_key, model=self.backend.model, detections=detections,
                        image_width_px=width_px, image_height_px=height_px, cached=False,
                    )
                    self.cache.put(cache_keys[frame_key], response)
                    results[frame_key] = response
        return [results[k] for k in canonical]

    def _read_frame(self, frame_key: str) -> FrameData:
        channels = self.backend.channels
        specs = {name: CHANNEL_SPECS[Channel(name)] for name in channels}
        arrays = self.frames.get_frame(frame_key, channels, specs)
        meta = self.frames.get_frame_meta(frame_key) if Channel.SEMANTIC in channels else {}
        first = arrays[channels[0]]
        check_size(int(first.shape[0]), int(first.shape[1]), self.max_image_pixels)
        rgb = arrays.get(Channel.RGB)
        semantic = arrays.get(Channel.SEMANTIC)
        return FrameData(
            rgb=None if rgb is None else np.asarray(rgb, dtype=np.uint8),
            semantic=None if semantic is None else np.asarray(semantic, dtype=np.int32),
            meta=meta,
        )

    # -- uploaded images (never cached: they have no key) --------------------
    def detect_image(self, data: bytes, media_type: str) -> DetectResponse:
        self.ensure_loaded()
        if "rgb" not in self.backend.channels:
            raise ObjnavError(
                DetectorError.GROUND_TRUTH_UNAVAILABLE,
                f"the {self.backend.kind} backend reads a frame's semantic mask: send a frame key, "
                "not an image",
            )
        image = decode_image(data, media_type, self.max_image_pixels)
        detections = self.backend.detect_batch([FrameData(rgb=image.rgb)])[0]
        return DetectResponse(
            frame_key=None, model=self.backend.model, detections=detections,
            image_width_px=int(image.rgb.shape[1]), image_height_px=int(image.rgb.shape[0]),
            notes=image.notes,
        )
