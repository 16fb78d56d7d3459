"""Type aliases of the 2-D grids every service passes around, indexed (row, col).

One place for them, so a mask is the same type in the mapper, the planner and the simulator,
and a float grid says its precision in its name. Also the few mask operations the planner and the
mapper share (the agent-radius dilation, the nearest free cell), so both measure paths alike."""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
import numpy.typing as npt

BoolGrid = npt.NDArray[np.bool_]
"""(H, W) mask: occupied, explored, navigable, ... cells."""
Float32Grid = npt.NDArray[np.float32]
"""(H, W) float32 field, e.g. the planner's distances in cells."""
Float64Grid = npt.NDArray[np.float64]
"""(H, W) float64 field, e.g. the simulator's geodesic distances in metres."""


@lru_cache(maxsize=32)
def disk(radius_cells: int) -> npt.NDArray[np.uint8]:
    """Disk structuring element of shape (2r+1, 2r+1), as ``skimage.morphology.disk``."""
    r = np.arange(-radius_cells, radius_cells + 1)
    return ((r[:, None] ** 2 + r[None, :] ** 2) <= radius_cells**2).astype(np.uint8)


def dilate(mask: BoolGrid, radius_cells: int) -> BoolGrid:
    """Binary dilation by a disk; cells outside the array count as empty.

    The planner's agent-radius inflation; the mapper measures frontier distances on the same
    inflated obstacles, so a frontier's offered distance is the path the planner will walk."""
    if radius_cells <= 0 or not mask.any():
        return mask.copy()
    out = cv2.dilate(
        mask.view(np.uint8), disk(radius_cells), borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    return out.astype(bool)


def nearest_cell(candidates: BoolGrid, cell: tuple[int, int]) -> tuple[int, int] | None:
    """The True cell of ``candidates`` nearest (Euclidean) to ``cell``; None if there is none.

    Searches growing squares first, so a nearby answer costs little on a large grid.
    """
    rows, cols = candidates.shape
    r0, c0 = cell
    radius = 8
    while True:
        top, left = max(r0 - radius, 0), max(c0 - radius, 0)
        sub = candidates[top : r0 + radius + 1, left : c0 + radius + 1]
        found = np.argwhere(sub)
        covers_all = top == 0 and left == 0 and r0 + radius + 1 >= rows and c0 + radius + 1 >= cols
        if len(found):
            d2 = (found[:, 0] + top - r0) ** 2 + (found[:, 1] + left - c0) ** 2
            best = int(np.argmin(d2))
            # A hit in the square is the nearest overall only if it lies within the inscribed circle.
            if d2[best] <= radius**2 or covers_all:
                return int(found[best, 0] + top), int(found[best, 1] + left)
        elif covers_all:
            return None
        radius *= 2
