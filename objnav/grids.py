"""Type aliases of the 2-D grids every service passes around, indexed (row, col).

One place for them, so a mask is the same type in the mapper, the planner and the simulator,
and a float grid says its precision in its name."""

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
