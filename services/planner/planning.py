"""Between the contracts and the core: goals to cells, maps to grids, plans to responses.

Shared by the HTTP app and the in-process client so both answer the same.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Pose
from objnav.contracts.planner import (
    INLINE_MAP_CHANNELS,
    MAX_MAP_CELLS,
    MIN_MAP_CELLS,
    Goal,
    InlinePlanRequest,
    PlannerError,
    PlanOptions,
    PlanRequest,
    PlanResponse,
)
from objnav.encoding import decode_array, read_header
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from services.planner.core.planner import MapGrids, Plan, Planner
from services.planner.core.render import render_plan
from services.planner.core.stuck import EpisodeState
from services.planner.state import EpisodeStates


def goal_cells_of(goal: Goal, geometry: MapGeometry) -> npt.NDArray[np.int64]:
    """Goal cells (N, 2) as (row, col), from cells or episode-frame metres."""
    if goal.cells is not None:
        return np.asarray(goal.cells, np.int64).reshape(-1, 2)
    assert goal.xy_m is not None
    xy = np.asarray(goal.xy_m, np.float64).reshape(-1, 2)
    if not np.isfinite(xy).all():
        raise ObjnavError(PlannerError.GOAL_OUTSIDE_MAP, "goal.xy_m holds a non-finite value")
    rows, cols = geometry.cells_of(xy[:, 0], xy[:, 1])
    return np.stack([rows, cols], axis=1)


def grids_of(layout: LayoutMap, version: int | None) -> MapGrids:
    return MapGrids(layout.obstacle, layout.collision, layout.geometry, version)


def decode_inline_map(blob: bytes, max_nbytes: int) -> npt.NDArray[np.generic]:
    """Decode an inline map part after checking its header alone (shape (3, N, N), N at most
    MAX_MAP_CELLS, decoded size at most ``max_nbytes``), so a forged header costs nothing."""
    header = read_header(blob, "map")
    shape = header.shape
    if len(shape) != 3 or shape[0] != len(INLINE_MAP_CHANNELS) or max(shape[1:]) > MAX_MAP_CELLS:
        raise ObjnavError(
            PlannerError.INVALID_MAP,
            f"the map must have shape (3, N, N) with N <= {MAX_MAP_CELLS}, got {tuple(shape)}",
            shape=list(shape),
        )
    return decode_array(blob, name="map", max_nbytes=max_nbytes)


def layout_of_array(array: npt.NDArray[np.generic], cell_size_m: float) -> LayoutMap:
    """An inline map: ``(3, N, N)`` bool (or uint8 0/1, as the mapper's map route answers),
    channels :data:`INLINE_MAP_CHANNELS`."""
    n = MIN_MAP_CELLS if array.ndim < 2 else array.shape[-1]
    if array.dtype not in (np.bool_, np.uint8):
        raise ObjnavError(
            PlannerError.INVALID_MAP, f"the map must have dtype bool (or uint8 0/1), got {array.dtype.name}",
            dtype=array.dtype.name,
        )
    if array.dtype == np.uint8 and array.size and int(array.max()) > 1:
        raise ObjnavError(PlannerError.INVALID_MAP, "a uint8 map must hold only 0 and 1")
    if array.ndim != 3 or array.shape[0] != len(INLINE_MAP_CHANNELS) or array.shape[1] != array.shape[2]:
        raise ObjnavError(
            PlannerError.INVALID_MAP,
            f"the map must have shape (3, N, N) (channels {', '.join(INLINE_MAP_CHANNELS)}), "
            f"got {tuple(array.shape)}",
            shape=list(array.shape),
        )
    if not MIN_MAP_CELLS <= n <= MAX_MAP_CELLS:
        raise ObjnavError(
            PlannerError.INVALID_MAP, f"the map side must be {MIN_MAP_CELLS}..{MAX_MAP_CELLS} cells, got {n}",
            shape=list(array.shape),
        )
    obstacle, explored, collision = (np.ascontiguousarray(array[k], bool) for k in range(3))
    return LayoutMap(obstacle, explored, collision, MapGeometry(n, cell_size_m))


def array_of_layout(layout: LayoutMap) -> npt.NDArray[np.bool_]:
    return np.stack([getattr(layout, name) for name in INLINE_MAP_CHANNELS]).astype(bool)


def plan_step(
    planner: Planner,
    grids: MapGrids,
    pose: Pose,
    goal: Goal,
    options: PlanOptions,
    state: EpisodeState,
    collided: bool,
    cache_key: str | None,
    step: int | None = None,
) -> tuple[PlanResponse, Plan]:
    """Plan one step; ``state`` is updated (and remembers the request, for debug pictures)."""
    cells = goal_cells_of(goal, grids.geometry)
    plan = planner.plan(grids, pose, goal.kind, cells, options, state, collided, cache_key, step)
    state.last_request = last_request(pose, goal, options)
    return response_of(plan, grids.version), plan


def last_request(pose: Pose, goal: Goal, options: PlanOptions) -> dict[str, Any]:
    return {
        "pose": pose.model_dump(),
        "goal": goal.model_dump(exclude_none=True),
        "options": options.model_dump(),
    }


def response_of(plan: Plan, version: int | None) -> PlanResponse:
    return PlanResponse(
        action=plan.action,
        status=plan.status,
        short_term_goal_cell=plan.short_term_goal,
        path_cells=plan.path,
        remaining_m=_finite_or_none(plan.remaining_m),
        agent_cell=plan.agent_cell,
        start_cell=plan.start_cell,
        goal_cells_used=plan.goal_cells_used,
        failed_moves=plan.failed_moves,
        collision_cells_marked=plan.collision_cells_marked,
        recomputed=plan.recomputed,
        window=plan.window,
        map_version=version,
        notes=plan.notes,
    )


def _finite_or_none(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def plan_for_episode(
    planner: Planner,
    layout: LayoutMap,
    version: int | None,
    request: PlanRequest | InlinePlanRequest,
    states: EpisodeStates,
) -> PlanResponse:
    """One step: plan on the stuck state and store it, atomically (only if planning succeeded).
    An inline request without an episode id plans on a fresh state and keeps none."""
    grids = grids_of(layout, version)
    episode_id = request.episode_id

    def change(state: EpisodeState) -> PlanResponse:
        # Inline maps carry no version: the cache then compares the traversable cells itself.
        return plan_step(
            planner, grids, request.pose, request.goal, request.options, state, request.collided,
            episode_id, request.step,
        )[0]  # fmt: skip

    return states.update(episode_id, change) if episode_id else change(EpisodeState())


def debug_picture(planner: Planner, layout: LayoutMap, version: int | None, state: EpisodeState) -> bytes:
    """Re-plan the episode's last request (without touching its state) and draw it."""
    if not state.last_request:
        raise ObjnavError(PlannerError.PLAN_NOT_FOUND, "no plan was made for this episode yet")
    pose = Pose.model_validate(state.last_request["pose"])
    goal = Goal.model_validate(state.last_request["goal"])
    options = PlanOptions.model_validate(state.last_request["options"])
    dry = EpisodeState.from_json(state.to_json())
    dry.last_action = None  # the picture shows the plan, not a second stuck update
    _, plan = plan_step(planner, grids_of(layout, version), pose, goal, options, dry, False, None)
    collision = layout.collision | _collision_grid(dry, layout)
    return render_plan(plan, layout.obstacle, collision, pose.heading_rad)


def _collision_grid(state: EpisodeState, layout: LayoutMap) -> npt.NDArray[np.bool_]:
    grid = np.zeros_like(layout.collision)
    if state.collision_cells:
        cells = np.asarray(state.collision_cells, np.int64)
        grid[cells[:, 0], cells[:, 1]] = True
    return grid
