"""Planner contracts: from a layout map, a pose and a long-term goal to the next action.

Routes (see docs/planner.md):

- ``POST /v1/plan`` (JSON :class:`PlanRequest`): the map is read from Redis at
  ``keys.episode(episode_id, "map")`` (written by the mapper).
- ``POST /v1/plan/inline`` (``multipart/form-data``): part ``request`` holds an
  :class:`InlinePlanRequest` (JSON), part ``map`` the map as one encoded array
  (:mod:`objnav.encoding`) of shape ``(3, N, N)``, dtype bool, channels
  :data:`INLINE_MAP_CHANNELS`.
- ``GET /v1/plan/{episode_id}/debug.png``: the distance field, path and goal of the
  episode's last plan, redrawn from the stored map.

Grids are (row, col) in :class:`objnav.geometry.MapGeometry`; poses are in the
episode frame (:class:`objnav.contracts.common.Pose`).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

from objnav.contracts.common import FORWARD_STEP_M, TURN_ANGLE_DEG, Action, Identifier, Pose, PositionM
from objnav.errors import register_codes

PLANNER_STATE_PART = "planner-state"
"""``keys.episode(episode_id, PLANNER_STATE_PART)``: the planner's per-episode stuck state, a versioned
hash (field ``state``: JSON) updated by compare-and-set, so concurrent plans lose no update."""
PLANNER_STATE_FIELD = "state"

INLINE_MAP_CHANNELS: tuple[str, ...] = ("obstacle", "explored", "collision")
"""Order of the channels of an inline map array (same meaning as :mod:`objnav.layout_map`)."""

MAX_STEP = 1_000_000
MIN_MAP_CELLS = 16
MAX_MAP_CELLS = 4096
MAX_GOAL_CELLS = 10_000
"""Most cells or points of one goal (policies send one; an object region fits easily)."""
MAX_CELL_INDEX = 1 << 20
"""Largest |row| or |col| of a goal cell: beyond any map (GOAL_OUTSIDE_MAP), well inside int64."""
CellIndex = Annotated[int, Field(ge=-MAX_CELL_INDEX, le=MAX_CELL_INDEX)]
CellRC = tuple[int, int]
GoalCellRC = tuple[CellIndex, CellIndex]


class PlannerError(StrEnum):
    GOAL_OUTSIDE_MAP = "GOAL_OUTSIDE_MAP"
    POSE_OUTSIDE_MAP = "POSE_OUTSIDE_MAP"
    NO_TRAVERSABLE_AREA = "NO_TRAVERSABLE_AREA"
    MAP_NOT_FOUND = "MAP_NOT_FOUND"
    INVALID_MAP = "INVALID_MAP"
    PLAN_NOT_FOUND = "PLAN_NOT_FOUND"


register_codes(
    {
        PlannerError.GOAL_OUTSIDE_MAP: 422,
        PlannerError.POSE_OUTSIDE_MAP: 422,
        PlannerError.NO_TRAVERSABLE_AREA: 422,
        PlannerError.MAP_NOT_FOUND: 404,
        PlannerError.INVALID_MAP: 422,
        PlannerError.PLAN_NOT_FOUND: 404,
    }
)


class GoalKind(StrEnum):
    OBJECT = "object"
    """Cells of a localised goal object: the planner answers ``stop`` once it is reached."""
    FRONTIER = "frontier"
    """A frontier: once reached the status is ``reached`` with no action (pick another goal)."""
    POINT = "point"
    """A point or area of the map (e.g. a random sample): like a frontier, never ``stop``."""


class PlanStatus(StrEnum):
    MOVING = "moving"
    REACHED = "reached"
    UNREACHABLE = "unreachable"


class Goal(BaseModel):
    """A long-term goal: map cells ``[[row, col], ...]`` or episode-frame points ``[[x_m, y_m], ...]``."""

    model_config = ConfigDict(
        frozen=True,
        json_schema_extra={  # the "exactly one of cells / xy_m" rule, in the OpenAPI document too
            "oneOf": [
                {"required": ["cells"], "properties": {"cells": {"type": "array"}, "xy_m": {"type": "null"}}},
                {"required": ["xy_m"], "properties": {"xy_m": {"type": "array"}, "cells": {"type": "null"}}},
            ]
        },
    )

    kind: GoalKind
    cells: list[GoalCellRC] | None = Field(None, min_length=1, max_length=MAX_GOAL_CELLS)
    xy_m: list[tuple[PositionM, PositionM]] | None = Field(None, min_length=1, max_length=MAX_GOAL_CELLS)

    @model_validator(mode="after")
    def _exactly_one(self) -> Goal:
        if (self.cells is None) == (self.xy_m is None):
            raise ValueError("give exactly one of goal.cells or goal.xy_m")
        return self


class PlanOptions(BaseModel):
    """Per-request knobs; the defaults are the thesis's (../shared/PROTOCOL.md)."""

    model_config = ConfigDict(frozen=True)

    obstacle_dilation_cells: int = Field(3, ge=0, le=20, description="Agent radius as a disk, cells.")
    narrow_dilation_cells: int = Field(
        1,
        ge=0,
        le=20,
        description=(
            "A goal cut off at the agent radius but reachable around obstacles grown by this disk is "
            "planned to through the narrow passage, whose cells cost 4x (>= obstacle_dilation_cells: off)."
        ),
    )
    goal_dilation_cells: int = Field(10, ge=0, le=50, description="Goal region = goal dilated, cells.")
    step_cells: int = Field(5, ge=1, le=20, description="Short-term goal distance along the field.")
    reach_m: float = Field(0.25, gt=0.0, le=5.0, description="Reached within this of the goal region.")
    turn_angle_deg: float = Field(TURN_ANGLE_DEG, gt=0.0, le=180.0, description="One turn action.")
    forward_step_m: float = Field(
        FORWARD_STEP_M,
        gt=0.0,
        le=1.0,
        description=(
            "One forward move, m; where the move toward the short-term goal lands no nearer, "
            "another heading is taken."
        ),
    )
    collision_threshold_m: float = Field(
        0.10, ge=0.0, le=0.25, description="A forward move that moved less than this failed."
    )
    max_replans: int = Field(
        8, ge=1, le=100, description="Failed forward moves toward one goal before it is unreachable."
    )
    max_steps_without_progress: int = Field(
        100, ge=10, le=1000, description="Plans toward one goal with no progress before it is unreachable."
    )
    window_margin_cells: int = Field(
        80, ge=0, le=4096, description="Plan on agent+goal bounding box grown by this (0: whole map)."
    )
    use_cache: bool = Field(True, description="Reuse the distance field while goal and map allow it.")
    max_path_points: int = Field(400, ge=0, le=5000, description="Longest path returned (waypoints).")


class PlanRequest(BaseModel):
    """``POST /v1/plan``: plan on the episode's map stored in Redis."""

    episode_id: Identifier = Field(description="The map is read from keys.episode(episode_id, 'map').")
    pose: Pose
    goal: Goal
    options: PlanOptions = Field(default_factory=PlanOptions)
    collided: bool = Field(False, description="The last action was a forward move that the sim blocked.")
    step: int | None = Field(
        None,
        ge=0,
        le=MAX_STEP,
        description="Episode step this plan is for. A second plan for the same step (a retry, or a new "
        "goal chosen within the step) does not count the last move twice.",
    )


class InlinePlanRequest(BaseModel):
    """The ``request`` part of ``POST /v1/plan/inline``; the map travels in the ``map`` part."""

    episode_id: Identifier | None = Field(
        None, description="Keep stuck state (collisions, replans) under this episode; none: stateless."
    )
    pose: Pose
    goal: Goal
    options: PlanOptions = Field(default_factory=PlanOptions)
    collided: bool = False
    step: int | None = Field(None, ge=0, le=MAX_STEP, description="As in PlanRequest.")
    cell_size_m: float = Field(0.05, gt=0.0, le=1.0, description="Cell size of the inline map.")


class PlanResponse(BaseModel):
    """The next action and why. ``action`` is ``None`` when the policy must choose another goal."""

    action: Action | None = Field(
        description="None when the status is 'unreachable' or a non-object goal was reached."
    )
    status: PlanStatus
    short_term_goal_cell: CellRC | None = Field(None, description="Where the agent heads now.")
    path_cells: list[CellRC] = Field(
        default_factory=list,
        description="Waypoints from the start cell down the distance field, at most step_cells apart.",
    )
    remaining_m: float | None = Field(
        None, description="Geodesic (FMM) distance from the start cell to the goal region, metres."
    )
    agent_cell: CellRC = Field(description="The agent's cell from its pose.")
    start_cell: CellRC = Field(description="The cell planned from (the nearest traversable one if needed).")
    goal_cells_used: int = Field(description="Cells of the (dilated) goal region planned to.")
    failed_moves: int = Field(0, description="Failed forward moves toward this goal so far.")
    collision_cells_marked: int = Field(0, description="Cells this plan newly marked as collisions.")
    recomputed: bool = Field(description="Whether the distance field was computed for this plan.")
    window: tuple[int, int, int, int] = Field(
        description="Planned region: row0, col0, row1, col1 (exclusive)."
    )
    map_version: int | None = Field(None, description="Version of the stored map planned on.")
    notes: list[str] = Field(default_factory=list)
