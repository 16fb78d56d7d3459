"""The planner: map + pose + long-term goal -> next action (the thesis's FMM local policy).

One call of :meth:`Planner.plan`:

1. update the episode's stuck state (a failed forward move marks collision cells);
2. choose the window (agent and goal bounding box plus a margin; the whole map as fallback);
3. traversable = not(obstacles dilated by the agent's radius) and not(collision cells);
   goal region = goal cells dilated (thesis: disk of 10 cells);
4. the FMM distance field from the goal region (reused from the cache when that gives the
   same plan, see :mod:`services.planner.core.cache`);
5. short-term goal = the least-distance cell within ``step_cells`` of the agent; turn toward
   it or move forward; reached within ``reach_m`` of the goal region.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import GoalKind, PlannerError, PlanOptions, PlanStatus
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.cache import FieldCache, FieldEntry, field_still_valid
from services.planner.core.field import distance_field
from services.planner.core.grid import (
    Cell,
    dilate,
    distance_to_mask_cells,
    nearest_cell,
)
from services.planner.core.policy import action_toward, path_waypoints, short_term_goal
from services.planner.core.stuck import EpisodeState, forward_failed, mark_collision
from services.planner.core.window import (
    Window,
    argmin_where,
    keeps_agent_inside,
    nearest_reachable,
    plan_window,
    traversable_in_window,
)

PROGRESS_M = 0.05
"""Getting this much closer to the goal than ever before counts as progress."""
REBASE_M = 1.0
"""The remaining distance growing by more than this means the map changed: progress restarts."""
MAX_CHECKED_POINTS = 5000
"""The cache's validity test follows the cached path this far (25 km at 5 cells a point)."""
ESCAPE_CELLS = 20
"""From inside an obstacle, step to a free cell up to this far (1 m) that can reach the goal."""


@dataclass
class MapGrids:
    """The map channels the planner reads, shape (N, N) bool, and the stored map's version."""

    obstacle: BoolGrid
    collision: BoolGrid
    geometry: MapGeometry
    version: int | None = None


@dataclass
class Plan:
    action: Action | None
    status: PlanStatus
    short_term_goal: Cell | None
    path: list[Cell]
    remaining_m: float | None
    agent_cell: Cell
    start_cell: Cell
    goal_cells_used: int
    failed_moves: int
    collision_cells_marked: int
    recomputed: bool
    window: Window
    notes: list[str] = field(default_factory=list)
    field: Float32Grid | None = None
    """Distance field over ``window`` (cells); for pictures, not for the wire."""
    traversable: BoolGrid | None = None


def goal_key_of(kind: GoalKind, cells: npt.NDArray[np.int64]) -> str:
    digest = hashlib.blake2b(kind.value.encode(), digest_size=12)
    digest.update(np.ascontiguousarray(np.unique(cells, axis=0), np.int64).tobytes())
    return digest.hexdigest()


def check_inputs(grids: MapGrids, pose: Pose, goal_cells: npt.NDArray[np.int64]) -> Cell:
    """Typed errors for a pose or goal outside the map; returns the agent's cell."""
    geo = grids.geometry
    agent = geo.cell_of(pose.x_m, pose.y_m)
    if not geo.contains(*agent):
        raise ObjnavError(
            PlannerError.POSE_OUTSIDE_MAP,
            f"pose ({pose.x_m:.2f}, {pose.y_m:.2f}) m is cell {agent}, outside the "
            f"{geo.size_cells}x{geo.size_cells} map",
            cell=list(agent),
        )
    if goal_cells.ndim != 2 or goal_cells.shape[1] != 2 or len(goal_cells) == 0:
        raise ObjnavError(PlannerError.GOAL_OUTSIDE_MAP, "the goal has no cells")
    outside = (goal_cells < 0).any(axis=1) | (goal_cells >= geo.size_cells).any(axis=1)
    if outside.any():
        first = goal_cells[int(np.argmax(outside))]
        raise ObjnavError(
            PlannerError.GOAL_OUTSIDE_MAP,
            f"{int(outside.sum())} goal cell(s) outside the {geo.size_cells}x{geo.size_cells} map, "
            f"e.g. {first.tolist()}",
            cells_outside=int(outside.sum()),
        )
    return agent


class Planner:
    """Stateless apart from an optional :class:`FieldCache`; stuck state is passed in."""

    def __init__(self, cache: FieldCache | None = None) -> None:
        self.cache = cache

    def plan(
        self,
        grids: MapGrids,
        pose: Pose,
        kind: GoalKind,
        goal_cells: npt.NDArray[np.int64],
        options: PlanOptions,
        state: EpisodeState | None = None,
        collided: bool = False,
        cache_key: str | None = None,
        step: int | None = None,
    ) -> Plan:
        """Plan one step. ``state`` (if given) is updated in place; errors leave it untouched.

        ``step`` (the episode's step index, optional): a plan for the step already planned
        (a retried request, or a new goal chosen within the step) skips the stuck update,
        which that step's first plan made.
        """
        goal_cells = np.asarray(goal_cells, np.int64).reshape(-1, 2)
        agent = check_inputs(grids, pose, goal_cells)
        geo = grids.geometry
        goal_key = goal_key_of(kind, goal_cells)
        state = state if state is not None else EpisodeState()
        work = EpisodeState.from_json(state.to_json())  # commit to `state` only on success
        notes: list[str] = []
        work.start_goal(goal_key)
        marked: list[Cell] = []
        repeat = step is not None and step == work.last_step
        if not repeat and forward_failed(work, pose, collided, options.collision_threshold_m):
            marked = mark_collision(work, pose, geo)
            work.failed_moves += 1
            notes.append(f"forward move failed: marked {len(marked)} collision cell(s), replanning")
        plan = self._plan_field(grids, pose, agent, kind, goal_cells, goal_key, options, work, cache_key)
        plan.notes[:0] = notes
        plan.collision_cells_marked = len(marked)
        self._apply_stuck_limits(plan, work, options, count_progress=not repeat)
        plan.failed_moves = work.failed_moves
        work.last_pose = (pose.x_m, pose.y_m, pose.heading_rad)
        work.last_action = plan.action.value if plan.action else None
        work.steps += 1
        work.last_step = step
        state.__dict__.update(work.__dict__)
        return plan

    # -- stuck limits -----------------------------------------------------------
    @staticmethod
    def _apply_stuck_limits(
        plan: Plan, state: EpisodeState, options: PlanOptions, count_progress: bool
    ) -> None:
        if plan.status != PlanStatus.MOVING:
            return
        if plan.remaining_m is not None and count_progress:
            state.record_progress(plan.remaining_m, min_gain_m=PROGRESS_M, rebase_m=REBASE_M)
        why = None
        if state.failed_moves > options.max_replans:
            why = (
                f"{state.failed_moves} failed forward moves toward this goal "
                f"(max_replans {options.max_replans})"
            )
        elif state.plans_without_progress >= options.max_steps_without_progress:
            why = f"no progress toward this goal in {state.plans_without_progress} plans"
        if why:
            plan.status, plan.action = PlanStatus.UNREACHABLE, None
            plan.notes.append(f"goal unreachable: {why}")

    # -- the field and the action ---------------------------------------------------
    def _plan_field(
        self,
        grids: MapGrids,
        pose: Pose,
        agent: Cell,
        kind: GoalKind,
        goal_cells: npt.NDArray[np.int64],
        goal_key: str,
        options: PlanOptions,
        state: EpisodeState,
        cache_key: str | None,
    ) -> Plan:
        size = grids.geometry.size_cells
        field_key = f"{goal_key}:{options.goal_dilation_cells}:{options.obstacle_dilation_cells}"
        entry = self.cache.get(cache_key) if (self.cache and cache_key and options.use_cache) else None
        if entry is not None and (entry.goal_key != field_key or entry.geometry != grids.geometry):
            entry = None  # another goal, or another map (an inline map under the same episode id)
        margin = options.window_margin_cells
        if (
            entry is not None
            and not entry.whole_map_fallback
            and margin > 0
            and not keeps_agent_inside(entry.window, agent, size, margin // 2)
        ):
            entry = None
        if entry is not None:
            window = entry.window
        elif margin == 0:
            window = (0, 0, size, size)
        else:
            grow = margin + options.goal_dilation_cells + options.obstacle_dilation_cells
            window = plan_window(agent, goal_cells, size, grow)
        args = (grids, pose, agent, kind, goal_cells, field_key, options, state)
        result = self._plan_in_window(*args, entry, window)
        if result is None:  # not reachable inside the window: the whole map decides
            result = self._plan_in_window(*args, None, (0, 0, size, size))
            assert result is not None
        plan, new_entry = result
        if self.cache is not None and cache_key and options.use_cache and new_entry is not None:
            self.cache.put(cache_key, new_entry)
        return plan

    def _plan_in_window(
        self,
        grids: MapGrids,
        pose: Pose,
        agent: Cell,
        kind: GoalKind,
        goal_cells: npt.NDArray[np.int64],
        field_key: str,
        options: PlanOptions,
        state: EpisodeState,
        entry: FieldEntry | None,
        window: Window,
    ) -> tuple[Plan, FieldEntry | None] | None:
        """The plan and the field entry it computed (None if reused); None if unreachable here."""
        size = grids.geometry.size_cells
        whole = window == (0, 0, size, size)
        r0, c0 = window[:2]
        trav = traversable_in_window(
            grids.obstacle, grids.collision, state.collision_cells, window, options.obstacle_dilation_cells
        )
        if not trav.any():
            if whole:
                raise ObjnavError(PlannerError.NO_TRAVERSABLE_AREA, "no traversable cell in the map")
            return None
        notes: list[str] = []
        agent_w = (agent[0] - r0, agent[1] - c0)
        start = agent_w
        if not trav[start]:
            near = nearest_cell(trav, start)
            assert near is not None
            start = near
            away_m = np.hypot(start[0] - agent_w[0], start[1] - agent_w[1]) * grids.geometry.cell_size_m
            notes.append(
                f"agent in obstacle: used nearest free cell {[start[0] + r0, start[1] + c0]} "
                f"({away_m:.2f} m away)"
            )
        region = np.zeros(trav.shape, bool)
        region[goal_cells[:, 0] - r0, goal_cells[:, 1] - c0] = True
        region = dilate(region, options.goal_dilation_cells)
        substitute: str | None = None
        new_entry: FieldEntry | None = None
        reused_path = None
        if entry is not None:
            reused_path = self._reuse(entry, trav, start, options, grids.version, state, pose.heading_rad)
        if entry is not None and reused_path is not None:
            fld, goal_distance = entry.field, entry.goal_distance
            trav_used = entry.traversable
            seeds_count = int(((fld == 0) & trav_used).sum())
        else:
            seeds = region & trav
            goal_distance = distance_to_mask_cells(region)
            if not seeds.any():
                cell = argmin_where(goal_distance, trav)
                seeds = np.zeros_like(trav)
                seeds[cell] = True
                substitute = (
                    f"goal region has no traversable cell: planning to the nearest one "
                    f"{[cell[0] + r0, cell[1] + c0]}, "
                    f"{goal_distance[cell] * grids.geometry.cell_size_m:.2f} m from the goal region"
                )
            fld = distance_field(trav, seeds)
            if not np.isfinite(fld[start]) and start != agent_w:
                # The nearest free cell is cut off (a pocket behind the noise): try the nearest
                # free cell that does reach the goal.
                near = nearest_cell(np.isfinite(fld), agent_w)
                if near is not None and math.dist(near, agent_w) <= ESCAPE_CELLS:
                    start = near
                    notes[-1] = (
                        f"agent in obstacle: used nearest free cell that reaches the goal "
                        f"{[start[0] + r0, start[1] + c0]} "
                        f"({math.dist(near, agent_w) * grids.geometry.cell_size_m:.2f} m away)"
                    )
            if not np.isfinite(fld[start]):
                if not whole:
                    return None
                cell = nearest_reachable(trav, start, goal_distance)
                seeds = np.zeros_like(trav)
                seeds[cell] = True
                fld = distance_field(trav, seeds)
                substitute = (
                    f"goal unreachable from the agent: planning to the nearest reachable cell "
                    f"{[cell[0] + r0, cell[1] + c0]}, "
                    f"{goal_distance[cell] * grids.geometry.cell_size_m:.2f} m from the goal region"
                )
            trav_used = trav
            seeds_count = int(seeds.sum())
            # A substituted goal is not the goal: its field is never reused for a later step.
            new_entry = FieldEntry(
                field_key if substitute is None else f"{field_key}:substitute",
                window,
                trav,
                fld,
                goal_distance,
                grids.version,
                grids.geometry,
                state.collisions_marked,
                whole_map_fallback=whole and options.window_margin_cells > 0,
            )
        if substitute:
            notes.append(substitute)
        cell_m = grids.geometry.cell_size_m
        remaining_m = float(fld[start]) * cell_m
        path_w = reused_path or path_waypoints(
            fld, start, options.step_cells, max(options.max_path_points, 1), pose.heading_rad
        )
        to_map = [(r + r0, c + c0) for r, c in path_w[: options.max_path_points]]
        plan = Plan(
            action=None,
            status=PlanStatus.MOVING,
            short_term_goal=None,
            path=to_map,
            remaining_m=remaining_m,
            agent_cell=agent,
            start_cell=(start[0] + r0, start[1] + c0),
            goal_cells_used=seeds_count,
            failed_moves=0,
            collision_cells_marked=0,
            recomputed=new_entry is not None,
            window=window,
            notes=notes,
            field=fld,
            traversable=trav_used,
        )
        if remaining_m < options.reach_m:
            if substitute:
                plan.status = PlanStatus.UNREACHABLE
                plan.notes.append("reached the nearest reachable cell: the goal itself is unreachable")
            else:
                plan.status = PlanStatus.REACHED
                plan.action = Action.STOP if kind == GoalKind.OBJECT else None
            return plan, new_entry
        stg = short_term_goal(fld, start, options.step_cells, pose.heading_rad)
        plan.short_term_goal = (stg[0] + r0, stg[1] + c0)
        agent_rc = _fractional_cell(grids.geometry, pose)
        plan.action = action_toward(
            (agent_rc[0] - r0, agent_rc[1] - c0), pose.heading_rad, stg, options.turn_angle_deg
        )
        return plan, new_entry

    def _reuse(
        self,
        entry: FieldEntry,
        trav: BoolGrid,
        start: Cell,
        options: PlanOptions,
        version: int | None,
        state: EpisodeState,
        heading_rad: float,
    ) -> list[Cell] | None:
        """The path on the cached field if that field still gives this step's plan, else None."""
        if not np.isfinite(entry.field[start]) or not entry.traversable[start]:
            return None
        path = path_waypoints(entry.field, start, options.step_cells, MAX_CHECKED_POINTS, heading_rad)
        same_map = version is not None and version == entry.map_version
        if same_map and state.collisions_marked == entry.collision_count:
            return path
        return path if field_still_valid(entry, trav, path, options.step_cells) else None


def _fractional_cell(geometry: MapGeometry, pose: Pose) -> tuple[float, float]:
    row0, col0 = geometry.origin_cell
    return row0 - pose.y_m / geometry.cell_size_m, col0 + pose.x_m / geometry.cell_size_m
