"""Masks on the map grid: traversable cells, the goal region, nearest cells.

All arrays are (rows, cols) in the grid of :class:`objnav.geometry.MapGeometry`.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from objnav.grids import BoolGrid, dilate, disk, nearest_cell

Cell = tuple[int, int]
__all__ = ["Cell", "dilate", "disk", "distance_to_mask_cells", "nearest_cell", "traversable_mask"]


def traversable_mask(
    obstacle: BoolGrid, collision: BoolGrid, obstacle_dilation_cells: int
) -> BoolGrid:
    """Thesis: not(obstacles dilated by a disk of the agent's radius) and not(collision cells)."""
    blocked = dilate(obstacle, obstacle_dilation_cells)
    blocked |= collision
    return ~blocked


def distance_to_mask_cells(mask: BoolGrid) -> npt.NDArray[np.float32]:
    """Euclidean distance (cells) from every cell to the nearest True cell (inf if none)."""
    if not mask.any():
        return np.full(mask.shape, np.inf, np.float32)
    src = np.where(mask, 0, 255).astype(np.uint8)
    out: npt.NDArray[np.float32] = np.asarray(
        cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE), np.float32
    )
    return out
