"""The ground-truth backend: boxes of the visible instances, from a frame's semantic mask.

For ablations (a perfect detector) and for tests that must not depend on the learned
model. It needs what only a simulator knows: the ``semantic`` channel (instance ids)
and ``meta["instance_categories"]`` (``{"<instance id>": "<category>"}``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import GROUND_TRUTH_SOURCE, Detection
from objnav.contracts.detector import DetectorError
from objnav.errors import ObjnavError
from objnav.masks import rle_from_indices
from services.detector.core.backend import FrameData
from services.detector.core.vocabulary import to_category

INSTANCE_CATEGORIES = "instance_categories"


BoxXYXY = tuple[float, float, float, float]


@dataclass(frozen=True)
class VisibleInstance:
    """One instance's visible pixels: its tight box and its sorted flat (row-major) pixel indices."""

    box_xyxy_px: BoxXYXY
    flat_px: npt.NDArray[np.int64]


def visible_instances(
    semantic: npt.NDArray[np.integer], ids: Sequence[int], min_pixels: int = 1
) -> dict[int, VisibleInstance]:
    """The visible pixels of the given instance ids in a mask (one pass over the image).

    Parameters
    ----------
    semantic : ndarray of shape (H, W), instance ids
    ids : instance ids of interest
    min_pixels : an instance covering fewer pixels counts as not visible

    Returns
    -------
    dict mapping id -> :class:`VisibleInstance`; the box is (x1, y1, x2, y2) in pixels, x =
    column, x2 and y2 one past the last covered column and row (so a single pixel at (r, c) is
    (c, r, c + 1, r + 1)). Ids absent from the mask are left out. Occluded parts are absent by
    construction: the semantic image holds the nearest surface of each pixel.
    """
    wanted = np.asarray(sorted(set(ids)), dtype=np.int64)
    flat = semantic.reshape(-1).astype(np.int64, copy=False)
    idx = np.flatnonzero(np.isin(flat, wanted))
    if idx.size == 0:
        return {}
    labels = flat[idx]
    order = np.argsort(labels, kind="stable")  # stable: each label's indices stay sorted
    labels, idx = labels[order], idx[order]
    uniq, starts, counts = np.unique(labels, return_index=True, return_counts=True)
    found: dict[int, VisibleInstance] = {}
    for label, start, count in zip(uniq, starts, counts, strict=True):
        if count < min_pixels:
            continue
        pixels = idx[start : start + count]
        r, c = np.divmod(pixels, semantic.shape[1])
        box = (float(c.min()), float(r.min()), float(c.max() + 1), float(r.max() + 1))
        found[int(label)] = VisibleInstance(box, pixels.astype(np.int64))
    return found


def instance_boxes(
    semantic: npt.NDArray[np.integer], ids: Sequence[int], min_pixels: int = 1
) -> dict[int, BoxXYXY]:
    """Tight boxes of the given instance ids in a mask (see :func:`visible_instances`)."""
    return {i: v.box_xyxy_px for i, v in visible_instances(semantic, ids, min_pixels).items()}


def parse_instance_categories(meta: Mapping[str, object], aliases: Mapping[str, str]) -> dict[int, str]:
    """``meta["instance_categories"]`` as {instance id: objnav category}; typed 422 if absent."""
    raw = meta.get(INSTANCE_CATEGORIES)
    if not isinstance(raw, Mapping):
        raise ObjnavError(
            DetectorError.GROUND_TRUTH_UNAVAILABLE,
            "the ground-truth backend needs a frame with a semantic channel and "
            f"meta[{INSTANCE_CATEGORIES!r}] (written by the simulator); this frame has none",
        )
    out: dict[int, str] = {}
    for key, name in raw.items():
        try:
            instance_id = int(key)
        except (TypeError, ValueError):
            raise ObjnavError(
                DetectorError.GROUND_TRUTH_UNAVAILABLE,
                f"meta[{INSTANCE_CATEGORIES!r}] has a non-integer instance id {key!r}",
            ) from None
        category = to_category(str(name), aliases)
        if category is not None and instance_id != 0:
            out[instance_id] = category
    return out


class GroundTruthBackend:
    """Detections read from the simulator's semantic mask (confidence 1.0, source ``ground-truth``).

    ``masks``: each detection carries its instance's visible pixels (``Detection.mask``); off,
    boxes only, as before masks existed (same cache entries as then).
    """

    kind = GROUND_TRUTH_SOURCE
    model = GROUND_TRUTH_SOURCE
    channels: tuple[str, ...] = ("semantic",)

    def __init__(self, aliases: Mapping[str, str], min_pixels: int = 1, masks: bool = True) -> None:
        self.aliases = dict(aliases)
        self.min_pixels = min_pixels
        self.masks = masks
        self.cache_id = f"{GROUND_TRUTH_SOURCE}:min_px={min_pixels}" + (":masks" if masks else "")

    def load(self) -> None:
        return None

    @property
    def load_error(self) -> str | None:
        return None

    def class_map(self) -> dict[str, str | None]:
        return {}

    def detect_batch(self, frames: Sequence[FrameData]) -> list[list[Detection]]:
        return [self.detect(frame) for frame in frames]

    def detect(self, frame: FrameData) -> list[Detection]:
        if frame.semantic is None:
            raise ObjnavError(
                DetectorError.GROUND_TRUTH_UNAVAILABLE,
                "the ground-truth backend reads a frame's semantic mask: send a frame key, not an image",
            )
        categories = parse_instance_categories(frame.meta, self.aliases)
        height, width = frame.semantic.shape
        visible = visible_instances(frame.semantic, list(categories), self.min_pixels)
        return [
            Detection(
                category=categories[instance_id],
                confidence=1.0,
                box_xyxy_px=seen.box_xyxy_px,
                source=GROUND_TRUTH_SOURCE,
                instance_id=instance_id,
                mask=rle_from_indices(seen.flat_px, height, width) if self.masks else None,
            )
            for instance_id, seen in sorted(visible.items())
        ]
