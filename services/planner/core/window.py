"""The planned region: a window of the map around the agent and the goal, and its cells."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.grid import Cell, traversable_mask

Window = tuple[int, int, int, int]
"""row0, col0, row1, col1 (exclusive) of the planned region in map cells."""


def plan_window(agent: Cell, goal_cells: npt.NDArray[np.int64], size: int, margin: int) -> Window:
    """Bounding box of the agent and the goal cells grown by ``margin``, clipped to the map."""
    rows = np.append(goal_cells[:, 0], agent[0])
    cols = np.append(goal_cells[:, 1], agent[1])
    return (
        max(int(rows.min()) - margin, 0),
        max(int(cols.min()) - margin, 0),
        min(int(rows.max()) + margin + 1, size),
        min(int(cols.max()) + margin + 1, size),
    )


def keeps_agent_inside(window: Window, agent: Cell, size: int, inner: int) -> bool:
    """Whether the agent is at least ``inner`` cells from every window edge inside the map."""
    r0, c0, r1, c1 = window
    row, col = agent
    return (
        (r0 == 0 or row - r0 >= inner)
        and (c0 == 0 or col - c0 >= inner)
        and (r1 == size or r1 - 1 - row >= inner)
        and (c1 == size or c1 - 1 - col >= inner)
    )


def traversable_in_window(
    obstacle: BoolGrid,
    collision: BoolGrid,
    collision_cells: list[tuple[int, int]],
    window: Window,
    dilation: int,
) -> BoolGrid:
    """Traversable cells of ``window``: map obstacles dilated, map and planner collision cells."""
    r0, c0, r1, c1 = window
    size = obstacle.shape[0]
    # Dilate on a window grown by the radius, so obstacles just outside still count.
    pr0, pc0 = max(r0 - dilation, 0), max(c0 - dilation, 0)
    pr1, pc1 = min(r1 + dilation, size), min(c1 + dilation, size)
    blocked = collision[pr0:pr1, pc0:pc1].copy()
    if collision_cells:
        cells = np.asarray(collision_cells, np.int64)
        keep = (cells[:, 0] >= pr0) & (cells[:, 0] < pr1) & (cells[:, 1] >= pc0) & (cells[:, 1] < pc1)
        blocked[cells[keep, 0] - pr0, cells[keep, 1] - pc0] = True
    trav = traversable_mask(obstacle[pr0:pr1, pc0:pc1], blocked, dilation)
    return np.ascontiguousarray(trav[r0 - pr0 : r1 - pr0, c0 - pc0 : c1 - pc0])


def argmin_where(values: Float32Grid, where: BoolGrid) -> Cell:
    """The cell of least ``values`` among the True cells of ``where``."""
    masked = np.where(where, values, np.inf)
    flat = int(np.argmin(masked))
    return int(flat // values.shape[1]), int(flat % values.shape[1])


def nearest_reachable(trav: BoolGrid, start: Cell, goal_distance: Float32Grid) -> Cell:
    """The cell of the start's 4-connected component nearest (Euclidean) to the goal region."""
    _, labels = cv2.connectedComponents(trav.view(np.uint8), connectivity=4)
    return argmin_where(goal_distance, labels == labels[start])
