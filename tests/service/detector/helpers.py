"""Frames and images for the detector's service tests."""

from __future__ import annotations

import io
import threading
from collections.abc import Sequence

import numpy as np
from PIL import Image

from objnav.contracts.common import Detection
from objnav.store import Store
from services.detector.core.backend import Backend, FrameData

SEMANTIC = np.zeros((48, 64), np.int32)
SEMANTIC[5:15, 10:30] = 4  # a bed
SEMANTIC[30:40, 40:50] = 8  # a chair
INSTANCE_CATEGORIES = {"4": "bed", "8": "chair", "11": "toilet"}  # 11 is out of view


def put_sim_frame(store: Store, frame_id: str, semantic: np.ndarray = SEMANTIC) -> str:
    rgb = np.full((*semantic.shape, 3), 90, np.uint8)
    return store.put_frame(
        frame_id,
        {"rgb": rgb, "depth": np.ones(semantic.shape, np.float32), "semantic": semantic},
        {"episode_id": "ep", "step": 0, "instance_categories": INSTANCE_CATEGORIES},
    )


def png(array: np.ndarray, mode: str | None = None) -> bytes:
    buf = io.BytesIO()
    image = Image.fromarray(array)
    (image.convert(mode) if mode else image).save(buf, format="PNG")
    return buf.getvalue()


def cache_keys(store: Store) -> list[bytes]:
    return sorted(store.redis.scan_iter("objnav:cache:detections:*"))


class CountingBackend:
    """Wraps a real backend and counts the frames it was asked to detect in."""

    def __init__(self, inner: Backend) -> None:
        self.inner = inner
        self.frames_detected = 0
        self._lock = threading.Lock()

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)

    def detect_batch(self, frames: Sequence[FrameData]) -> list[list[Detection]]:
        with self._lock:
            self.frames_detected += len(frames)
        return self.inner.detect_batch(frames)
