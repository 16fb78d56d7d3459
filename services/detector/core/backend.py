"""What every detection backend offers: a name, the channels it reads, and batched detection."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Detection


@dataclass(frozen=True)
class FrameData:
    """One image to detect in.

    rgb : ndarray of shape (H, W, 3), uint8, or None
    semantic : ndarray of shape (H, W), int32 instance ids (0 = none), or None
    meta : the frame's meta (``instance_categories`` for the ground-truth backend)
    """

    rgb: npt.NDArray[np.uint8] | None = None
    semantic: npt.NDArray[np.int32] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def size_hw_px(self) -> tuple[int, int]:
        array = self.rgb if self.rgb is not None else self.semantic
        if array is None:
            return (0, 0)
        return (int(array.shape[0]), int(array.shape[1]))


class Backend(Protocol):
    """A detector. ``model`` names backend and weights; ``cache_id`` also covers every setting
    that changes the output (weights digest, threshold, image size), so cached results of one
    configuration are never served for another."""

    kind: str
    model: str
    cache_id: str
    channels: tuple[str, ...]
    """Frame channels the backend reads (``("rgb",)`` or ``("semantic",)``)."""

    def load(self) -> None:
        """Load the model; raise :class:`WeightsError` saying what is wrong and what to do."""

    @property
    def load_error(self) -> str | None:
        """``None`` when ready, else the reason (set by a failed :meth:`load`)."""

    def class_map(self) -> dict[str, str | None]:
        """Model class name -> objnav category (``None``: dropped)."""

    def detect_batch(self, frames: Sequence[FrameData]) -> list[list[Detection]]:
        """Detections per frame, in input order."""


class WeightsError(RuntimeError):
    """The weights file is missing, unreadable or not a detection model."""
