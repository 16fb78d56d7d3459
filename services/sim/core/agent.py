"""The agent: Habitat's discrete actions on the navigable grid, no sliding along walls."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from objnav.contracts.common import FORWARD_STEP_M, TILT_ANGLE_DEG, TURN_ANGLE_DEG, Action, Pose
from objnav.geometry import wrap_angle_rad
from services.sim.core.navgrid import NavGrid

MAX_TILT_RAD = math.pi / 2


@dataclass(frozen=True)
class AgentState:
    """World frame: position (m), yaw (rad, counter-clockwise from +x), camera tilt (rad, up > 0)."""

    x_m: float
    y_m: float
    yaw_rad: float
    tilt_rad: float = 0.0


def act(nav: NavGrid, state: AgentState, action: Action) -> tuple[AgentState, bool]:
    """The state after ``action`` and whether a forward move was blocked (then the agent stays)."""
    if action == Action.MOVE_FORWARD:
        x = state.x_m + FORWARD_STEP_M * math.cos(state.yaw_rad)
        y = state.y_m + FORWARD_STEP_M * math.sin(state.yaw_rad)
        if not nav.segment_clear((state.x_m, state.y_m), (x, y)):
            return state, True
        return replace(state, x_m=x, y_m=y), False
    turn = math.radians(TURN_ANGLE_DEG)
    tilt = math.radians(TILT_ANGLE_DEG)
    if action == Action.TURN_LEFT:
        return replace(state, yaw_rad=wrap_angle_rad(state.yaw_rad + turn)), False
    if action == Action.TURN_RIGHT:
        return replace(state, yaw_rad=wrap_angle_rad(state.yaw_rad - turn)), False
    if action == Action.LOOK_UP:
        return replace(state, tilt_rad=min(MAX_TILT_RAD, state.tilt_rad + tilt)), False
    if action == Action.LOOK_DOWN:
        return replace(state, tilt_rad=max(-MAX_TILT_RAD, state.tilt_rad - tilt)), False
    return state, False  # stop


def episode_pose(start: AgentState, state: AgentState) -> Pose:
    """GPS + compass: the state in the episode frame (start = origin, x along the start heading)."""
    dx, dy = state.x_m - start.x_m, state.y_m - start.y_m
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    return Pose(
        x_m=c * dx + s * dy,
        y_m=-s * dx + c * dy,
        heading_rad=wrap_angle_rad(state.yaw_rad - start.yaw_rad),
        tilt_rad=state.tilt_rad,
    )
