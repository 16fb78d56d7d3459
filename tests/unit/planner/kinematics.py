"""A minimal stand-in for the simulator's motion: 0.25 m forward moves blocked by hidden obstacles.

Named as what it is: a test double for the agent's body (radius 0.18 m, no sliding),
so planner tests can run whole episodes on literal grids.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import AGENT_RADIUS_M, FORWARD_STEP_M, TURN_ANGLE_DEG, Action, Pose
from objnav.geometry import MapGeometry


def body_hits(world_obstacle: npt.NDArray[np.bool_], geo: MapGeometry, x_m: float, y_m: float) -> bool:
    row, col = geo.cell_of(x_m, y_m)
    radius = math.ceil(AGENT_RADIUS_M / geo.cell_size_m)
    for d_row in range(-radius, radius + 1):
        for d_col in range(-radius, radius + 1):
            r, c = row + d_row, col + d_col
            inside = 0 <= r < world_obstacle.shape[0] and 0 <= c < world_obstacle.shape[1]
            near = math.hypot(d_row, d_col) * geo.cell_size_m <= AGENT_RADIUS_M
            if near and (not inside or world_obstacle[r, c]):
                return True
    return False


def step(
    world_obstacle: npt.NDArray[np.bool_], geo: MapGeometry, pose: Pose, action: Action
) -> tuple[Pose, bool]:
    """The pose after ``action`` and whether a forward move was blocked."""
    if action == Action.MOVE_FORWARD:
        x = pose.x_m + FORWARD_STEP_M * math.cos(pose.heading_rad)
        y = pose.y_m + FORWARD_STEP_M * math.sin(pose.heading_rad)
        if body_hits(world_obstacle, geo, x, y):
            return pose, True
        return Pose(x_m=x, y_m=y, heading_rad=pose.heading_rad), False
    turn = math.radians(TURN_ANGLE_DEG)
    if action == Action.TURN_LEFT:
        return Pose(x_m=pose.x_m, y_m=pose.y_m, heading_rad=pose.heading_rad + turn), False
    if action == Action.TURN_RIGHT:
        return Pose(x_m=pose.x_m, y_m=pose.y_m, heading_rad=pose.heading_rad - turn), False
    return pose, False
