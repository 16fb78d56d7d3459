"""Instance masks as run-length encodings (:class:`objnav.contracts.masks.MaskRLE`) and back.

Encoding works on the sorted flat (row-major) indices of the mask's pixels, which is what a
labelled image gives for each of its labels at once; decoding gives the same indices back.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
import numpy.typing as npt

from objnav.contracts.masks import MaskRLE

FlatIndices = npt.NDArray[np.int64]


class MaskProblem(StrEnum):
    """Why a mask does not fit its frame (the mapper maps each to an error code)."""

    SIZE_MISMATCH = "size_mismatch"
    COUNTS_MISMATCH = "counts_mismatch"
    EMPTY = "empty"


def rle_from_indices(flat_px: FlatIndices, height_px: int, width_px: int) -> MaskRLE:
    """The RLE of the pixels ``flat_px`` (sorted, distinct, row-major) of a height x width frame."""
    total = height_px * width_px
    flat = np.asarray(flat_px, np.int64)
    if flat.size == 0:
        return MaskRLE(size_hw_px=(height_px, width_px), counts=[total])
    breaks = np.flatnonzero(np.diff(flat) != 1)
    starts = np.concatenate(([flat[0]], flat[breaks + 1]))
    ends = np.concatenate((flat[breaks] + 1, [flat[-1] + 1]))
    previous_end = np.concatenate(([0], ends[:-1]))
    runs = np.empty(2 * starts.size + 1, np.int64)
    runs[0:-1:2] = starts - previous_end  # background before each foreground run
    runs[1::2] = ends - starts
    runs[-1] = total - ends[-1]
    return MaskRLE(size_hw_px=(height_px, width_px), counts=runs.tolist())


def rle_from_bool(mask: npt.NDArray[np.bool_]) -> MaskRLE:
    """The RLE of a boolean (H, W) mask."""
    height, width = mask.shape
    return rle_from_indices(np.flatnonzero(mask.ravel()).astype(np.int64), int(height), int(width))


def mask_indices(mask: MaskRLE) -> FlatIndices:
    """Sorted flat (row-major) indices of the mask's foreground pixels.

    The counts must sum to the frame (:func:`mask_problem` says whether they do)."""
    counts = np.asarray(mask.counts, np.int64)
    ends = np.cumsum(counts)
    lengths = counts[1::2]
    starts = (ends - counts)[1::2]
    keep = lengths > 0
    lengths, starts = lengths[keep], starts[keep]
    if lengths.size == 0:
        return np.zeros(0, np.int64)
    offsets = np.cumsum(lengths) - lengths
    flat: FlatIndices = np.repeat(starts - offsets, lengths) + np.arange(int(lengths.sum()), dtype=np.int64)
    return flat


def bool_of(mask: MaskRLE) -> npt.NDArray[np.bool_]:
    """The (H, W) boolean mask."""
    height, width = mask.size_hw_px
    out = np.zeros(height * width, bool)
    out[mask_indices(mask)] = True
    return out.reshape(height, width)


def mask_problem(mask: MaskRLE, height_px: int, width_px: int) -> tuple[MaskProblem, str] | None:
    """Why ``mask`` does not fit a height x width frame, or None when it does."""
    height, width = mask.size_hw_px
    if (height, width) != (height_px, width_px):
        return (
            MaskProblem.SIZE_MISMATCH,
            f"the mask is {height}x{width} (HxW) but the frame is {height_px}x{width_px}",
        )
    total = sum(mask.counts)
    if total != height * width:
        return (
            MaskProblem.COUNTS_MISMATCH,
            f"the mask's counts sum to {total} pixels, the {height}x{width} frame has {height * width}",
        )
    if not any(mask.counts[1::2]):
        return MaskProblem.EMPTY, "the mask covers no pixel"
    return None
