"""The agent's motion model against the distance field: where one forward move lands.

The short-term goal is the least-distance cell within ``step_cells`` of the agent, and the action
turns toward it and moves forward one step (0.25 m, 5 cells). Where the way on is a gap a few
cells wide that meets the agent's line at an angle, the short-term goal can lie nearer than one
step: the move overshoots it onto a cell no nearer the goal, from there the short-term goal lies
back the other way, and the agent walks to and fro between two cells until the planner gives up
(a Gibson episode with ground truth: 400 steps, no collision). The headings the agent can move in
are its own plus whole turns, and the move's length is fixed, so this module reads the field where
each of those moves lands; the planner takes another heading when the one toward the short-term
goal brings the agent no nearer.
"""

from __future__ import annotations

import math

import numpy as np

from objnav.geometry import wrap_angle_rad
from objnav.grids import BoolGrid, Float32Grid

PROGRESS_CELLS = 1.5
"""A forward move must land this much nearer the goal along the field (cells). A landing is
read as the least distance of its 3x3 cells, the agent's position being known to a cell, so the
margin covers that neighbourhood's diagonal, so that the moves this rule takes bring the next
plan's start nearer, not to and fro."""


def landing_rc(
    agent_rc: tuple[float, float], heading_rad: float, forward_cells: float
) -> tuple[float, float]:
    """Where a forward move of ``forward_cells`` from ``agent_rc`` (fractional row, col) lands."""
    return (
        agent_rc[0] - math.sin(heading_rad) * forward_cells,
        agent_rc[1] + math.cos(heading_rad) * forward_cells,
    )


def landing_distance(field: Float32Grid, at_rc: tuple[float, float]) -> float:
    """The least field value of the 3x3 cells around ``at_rc``; inf where none is finite or the
    landing is off the field."""
    row, col = math.floor(at_rc[0] + 0.5), math.floor(at_rc[1] + 0.5)
    rows, cols = field.shape
    if not (0 <= row < rows and 0 <= col < cols):
        return math.inf
    block = field[max(row - 1, 0) : row + 2, max(col - 1, 0) : col + 2]
    finite = block[np.isfinite(block)]
    return float(finite.min()) if finite.size else math.inf


def reachable_headings(heading_rad: float, turn_rad: float) -> list[tuple[int, float]]:
    """The headings one or more whole turns away (and the present one), as (turns, heading):
    positive turns are to the left. Fewest turns first."""
    count = max(1, round(2.0 * math.pi / turn_rad))
    turns = sorted(range(-((count - 1) // 2), count // 2 + 1), key=lambda k: (abs(k), -k))
    return [(k, wrap_angle_rad(heading_rad + k * turn_rad)) for k in turns]


def heading_toward(heading_rad: float, direction_rad: float, turn_rad: float) -> float:
    """The heading, in whole turns from ``heading_rad``, that turning toward ``direction_rad``
    ends in (within half a turn of it, as the action toward a short-term goal turns)."""
    return min(
        (h for _, h in reachable_headings(heading_rad, turn_rad)),
        key=lambda h: abs(wrap_angle_rad(h - direction_rad)),
    )


def segment_free(free: BoolGrid, a_rc: tuple[float, float], b_rc: tuple[float, float]) -> bool:
    """Whether the straight move from ``a_rc`` to ``b_rc`` crosses only ``free`` cells (the
    cell it starts in excepted: the agent is already there)."""
    steps = max(2, math.ceil(2 * max(abs(b_rc[0] - a_rc[0]), abs(b_rc[1] - a_rc[1]))))
    start = (math.floor(a_rc[0] + 0.5), math.floor(a_rc[1] + 0.5))
    rows, cols = free.shape
    for i in range(1, steps + 1):
        t = i / steps
        row = math.floor(a_rc[0] + (b_rc[0] - a_rc[0]) * t + 0.5)
        col = math.floor(a_rc[1] + (b_rc[1] - a_rc[1]) * t + 0.5)
        if (row, col) == start:
            continue
        if not (0 <= row < rows and 0 <= col < cols) or not free[row, col]:
            return False
    return True


def progresses(
    field: Float32Grid, agent_rc: tuple[float, float], heading_rad: float, here: float, forward_cells: float
) -> bool:
    """Whether a forward move in ``heading_rad`` lands at least :data:`PROGRESS_CELLS` nearer."""
    landing = landing_distance(field, landing_rc(agent_rc, heading_rad, forward_cells))
    return landing < here - PROGRESS_CELLS


def best_progress_heading(
    field: Float32Grid,
    free: BoolGrid,
    agent_rc: tuple[float, float],
    heading_rad: float,
    here: float,
    forward_cells: float,
    turn_rad: float,
) -> float | None:
    """Of the headings the agent can turn to, the one whose forward move lands nearest the goal
    (at least :data:`PROGRESS_CELLS` nearer than ``here``) along a straight move over ``free``
    cells; fewest turns break ties. None when no move progresses."""
    best: tuple[float, float] | None = None
    for _, heading in reachable_headings(heading_rad, turn_rad):
        at = landing_rc(agent_rc, heading, forward_cells)
        value = landing_distance(field, at)
        if value >= here - PROGRESS_CELLS or not segment_free(free, agent_rc, at):
            continue
        if best is None or value < best[0]:
            best = (value, heading)
    return None if best is None else best[1]
