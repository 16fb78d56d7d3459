"""The planned region: a window of the map around the agent and the goal, and its cells."""

from __future__ import annotations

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
    visited_cells: list[tuple[int, int]] | None = None,
) -> tuple[BoolGrid, BoolGrid]:
    """Traversable cells of ``window``: not the map obstacles dilated, except the cells the agent
    walked (``visited_cells``), and never the map's and the planner's collision cells. Also the
    walked cells that only the walk opens (the dilated obstacles cover them)."""
    r0, c0, r1, c1 = window
    size = obstacle.shape[0]
    # Dilate on a window grown by the radius, so obstacles just outside still count.
    pr0, pc0 = max(r0 - dilation, 0), max(c0 - dilation, 0)
    pr1, pc1 = min(r1 + dilation, size), min(c1 + dilation, size)
    blocked = collision[pr0:pr1, pc0:pc1].copy()
    _set_cells(blocked, collision_cells, (pr0, pc0, pr1, pc1))
    trav = traversable_mask(obstacle[pr0:pr1, pc0:pc1], blocked, dilation)
    opened = np.zeros_like(trav)
    if visited_cells:
        _set_cells(opened, visited_cells, (pr0, pc0, pr1, pc1))
        opened &= ~trav & ~blocked
        trav |= opened
    inner = (slice(r0 - pr0, r1 - pr0), slice(c0 - pc0, c1 - pc0))
    return np.ascontiguousarray(trav[inner]), np.ascontiguousarray(opened[inner])


def _set_cells(grid: BoolGrid, cells: list[tuple[int, int]], window: Window) -> None:
    """Set the map ``cells`` that fall in ``window`` (``grid`` covers it) to True."""
    if not cells:
        return
    r0, c0, r1, c1 = window
    rc = np.asarray(cells, np.int64)
    keep = (rc[:, 0] >= r0) & (rc[:, 0] < r1) & (rc[:, 1] >= c0) & (rc[:, 1] < c1)
    grid[rc[keep, 0] - r0, rc[keep, 1] - c0] = True


def argmin_where(values: Float32Grid, where: BoolGrid) -> Cell:
    """The cell of least ``values`` among the True cells of ``where``."""
    masked = np.where(where, values, np.inf)
    flat = int(np.argmin(masked))
    return int(flat // values.shape[1]), int(flat % values.shape[1])
