"""From a distance field to a short-term goal, a path and a discrete action (thesis local policy)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Action
from objnav.geometry import grid_heading_rad, wrap_angle_rad
from objnav.grids import Float32Grid
from services.planner.core.grid import Cell


@lru_cache(maxsize=32)
def _disk_offsets(radius_cells: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    r = np.arange(-radius_cells, radius_cells + 1)
    d_row, d_col = np.meshgrid(r, r, indexing="ij")
    inside = d_row**2 + d_col**2 <= radius_cells**2
    return d_row[inside], d_col[inside]


TIE_CELLS = 1e-3
"""Distances this close are equal: FMM on a window or an older map differs by float noise."""


def short_term_goal(
    field: Float32Grid, start: Cell, step_cells: int, heading_rad: float | None = None
) -> Cell:
    """The cell of least distance within a disk of ``step_cells`` around ``start`` (thesis: 5).

    Unlike the thesis's plain argmin, the straight segment from ``start`` to the chosen
    cell must stay on traversable (finite) cells, so that heading for it does not cut a
    corner of the agent-radius margin; the next best cell is taken when it does not.
    Cells within :data:`TIE_CELLS` of each other are ties, broken by the smallest turn
    from ``heading_rad`` when given (else by position), so that equal routes give one
    answer whatever grid the field came from. Returns ``start`` when no cell is closer.
    """
    d_row, d_col = _disk_offsets(step_cells)
    rows = d_row + start[0]
    cols = d_col + start[1]
    inside = (rows >= 0) & (rows < field.shape[0]) & (cols >= 0) & (cols < field.shape[1])
    rows, cols = rows[inside], cols[inside]
    values = field[rows, cols]
    here = field[start]
    order = np.argsort(values, kind="stable")
    k = 0
    while k < len(order) and values[order[k]] < here:
        # The block of ties starting at k, clear cells only, best first.
        tied = [i for i in order[k:] if values[i] <= values[order[k]] + TIE_CELLS]
        clear = [i for i in tied if _clear(field, start, (int(rows[i]), int(cols[i])))]
        if clear:
            best = (
                min(clear, key=lambda i: _turn(start, rows[i], cols[i], heading_rad))
                if heading_rad is not None
                else clear[0]
            )
            return int(rows[best]), int(cols[best])
        k += len(tied)
    return start


def _turn(start: Cell, row: int, col: int, heading_rad: float) -> float:
    return abs(wrap_angle_rad(grid_heading_rad(row - start[0], col - start[1]) - heading_rad))


def _clear(field: Float32Grid, a: Cell, b: Cell) -> bool:
    """Whether every cell on the segment a-b has a finite distance."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1]))
    if n <= 1:
        return True
    t = np.arange(n + 1) / n
    # floor(x + 0.5), not rint: rint rounds halves to even, which depends on the cell's
    # parity and so would change with the window's offset.
    rows = np.floor(a[0] + (b[0] - a[0]) * t + 0.5).astype(np.int64)
    cols = np.floor(a[1] + (b[1] - a[1]) * t + 0.5).astype(np.int64)
    return bool(np.isfinite(field[rows, cols]).all())


def path_waypoints(
    field: Float32Grid, start: Cell, step_cells: int, max_points: int, heading_rad: float | None = None
) -> list[Cell]:
    """Repeated short-term goals from ``start`` down to the goal region (start included).

    Ties are broken by the agent's heading for the first step, then by the direction of
    the previous step, so the path starts at the short-term goal the action heads for.
    """
    path = [start]
    cell, heading = start, heading_rad
    while len(path) < max_points and field[cell] > 0.0:
        nxt = short_term_goal(field, cell, step_cells, heading)
        if nxt == cell:
            break
        heading = grid_heading_rad(nxt[0] - cell[0], nxt[1] - cell[1])
        path.append(nxt)
        cell = nxt
    return path


def action_toward(
    agent_rc: tuple[float, float], heading_rad: float, target: Cell, turn_angle_deg: float
) -> Action:
    """Turn toward ``target`` until it lies within half a turn of the heading, then move forward.

    ``agent_rc`` is the agent's position in fractional (row, col), so that a target in
    the agent's own cell does not give an arbitrary direction.
    """
    d_row, d_col = target[0] - agent_rc[0], target[1] - agent_rc[1]
    if d_row == 0 and d_col == 0:
        return Action.MOVE_FORWARD
    relative = wrap_angle_rad(grid_heading_rad(d_row, d_col) - heading_rad)
    half_turn = math.radians(turn_angle_deg) / 2.0
    if relative > half_turn:
        return Action.TURN_LEFT
    if relative < -half_turn:
        return Action.TURN_RIGHT
    return Action.MOVE_FORWARD
