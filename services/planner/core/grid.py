"""Masks on the map grid: traversable cells, the goal region, nearest cells.

All arrays are (rows, cols) in the grid of :class:`objnav.geometry.MapGeometry`.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from objnav.grids import BoolGrid, dilate, disk

Cell = tuple[int, int]
__all__ = ["Cell", "dilate", "disk", "distance_to_mask_cells", "nearest_cell", "traversable_mask"]


def traversable_mask(
    obstacle: BoolGrid, collision: BoolGrid, obstacle_dilation_cells: int
) -> BoolGrid:
    """Thesis: not(obstacles dilated by a disk of the agent's radius) and not(collision cells)."""
    blocked = dilate(obstacle, obstacle_dilation_cells)
    blocked |= collision
    return ~blocked


def nearest_cell(candidates: BoolGrid, cell: Cell) -> Cell | None:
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


def distance_to_mask_cells(mask: BoolGrid) -> npt.NDArray[np.float32]:
    """Euclidean distance (cells) from every cell to the nearest True cell (inf if none)."""
    if not mask.any():
        return np.full(mask.shape, np.inf, np.float32)
    src = np.where(mask, 0, 255).astype(np.uint8)
    out: npt.NDArray[np.float32] = np.asarray(
        cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE), np.float32
    )
    return out
