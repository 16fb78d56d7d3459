"""The planner: map + pose + long-term goal -> next action (the thesis's FMM local policy).

One call of :meth:`Planner.plan`:

1. update the episode's stuck state (a failed forward move marks collision cells, and is
   remembered: the same move from the same pose is never planned again);
2. choose the window (agent and goal bounding box plus a margin; the whole map as fallback);
3. traversable = not(obstacles dilated by the agent's radius) and not(collision cells);
   goal region = goal cells dilated (thesis: disk of 10 cells);
4. the FMM distance field from the goal region (reused from the cache when that gives the
   same plan, see :mod:`services.planner.core.cache`);
5. short-term goal = the least-distance cell within ``step_cells`` of the agent; turn toward
   it or move forward; reached within ``reach_m`` of the goal region. Where a forward move
   toward it already failed from this pose, head the nearest way that has not failed instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import GoalKind, PlannerError, PlanOptions, PlanStatus
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.actions import avoid_blocked_move, head_where_a_move_progresses
from services.planner.core.cache import FieldCache, FieldEntry, field_still_valid
from services.planner.core.field import distance_field_over
from services.planner.core.grid import Cell, distance_to_mask_cells
from services.planner.core.inputs import (
    MapGrids,
    Plan,
    PlanInputs,
    WindowView,
    check_inputs,
    fractional_cell,
    goal_key_of,
)
from services.planner.core.policy import action_toward, path_waypoints, short_term_goal
from services.planner.core.stuck import (
    EpisodeState,
    forward_failed,
    mark_collision,
    record_walk,
    remember_blocked_move,
)
from services.planner.core.target import Target, choose_target, start_cell
from services.planner.core.window import Window, keeps_agent_inside, plan_window, traversable_in_window

__all__ = ["MapGrids", "Plan", "Planner"]

PROGRESS_M = 0.05
"""Getting this much closer to the goal than ever before counts as progress."""
REBASE_M = 1.0
"""The remaining distance growing by more than this means the map changed: progress restarts."""
MAX_CHECKED_POINTS = 5000
"""The cache's validity test follows the cached path this far (25 km at 5 cells a point)."""


@dataclass(frozen=True)
class FieldChoice:
    """The distance field a plan follows: reused from the cache (``reused_path`` set) or
    computed now (``entry`` set), from ``start`` (window cells)."""

    field: Float32Grid
    traversable: BoolGrid
    seeds_count: int
    start: Cell
    substitute: str | None = None
    entry: FieldEntry | None = None
    reused_path: list[Cell] | None = None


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
        goal_key = goal_key_of(kind, goal_cells)
        state = state if state is not None else EpisodeState()
        work = state.copy()  # commit to `state` only on success
        work.start_goal(goal_key)
        repeat = step is not None and step == work.last_step
        marked, notes = _stuck_update(work, pose, grids.geometry, collided, options, repeat)
        field_key = f"{goal_key}:{options.goal_dilation_cells}:{options.obstacle_dilation_cells}"
        inputs = PlanInputs(grids, pose, agent, kind, goal_cells, field_key, options, work)
        plan = self._plan_field(inputs, cache_key)
        plan.notes[:0] = notes
        plan.collision_cells_marked = len(marked)
        _apply_stuck_limits(plan, work, options, count_progress=not repeat)
        avoid_blocked_move(plan, work, pose, grids.geometry, options)
        plan.failed_moves = work.failed_moves
        work.last_pose = (pose.x_m, pose.y_m, pose.heading_rad)
        work.last_action = plan.action.value if plan.action else None
        work.steps += 1
        work.last_step = step
        state.update_from(work)
        return plan

    # -- the window and the field ---------------------------------------------------
    def _plan_field(self, inputs: PlanInputs, cache_key: str | None) -> Plan:
        """Plan in the window (the cached field's, if it still holds the agent); the whole map
        decides when the goal is not reachable inside it. A field cached from the whole map is
        reused there while it holds; once it does not, planning starts over in the window, as
        it would with no cache."""
        options, size = inputs.options, inputs.grids.geometry.size_cells
        use_cache = self.cache is not None and bool(cache_key) and options.use_cache
        entry = self.cache.get(cache_key) if (self.cache and cache_key and use_cache) else None
        entry = _usable_entry(inputs, entry)
        result = None
        if entry is not None and entry.whole_map_fallback:
            result = self._plan_in_window(inputs, entry, entry.window, fresh=False)
            entry = None
        if result is None:
            window = entry.window if entry is not None else _window_for(inputs)
            result = self._plan_in_window(inputs, entry, window)
        if result is None:  # not reachable inside the window: the whole map decides
            result = self._plan_in_window(inputs, None, (0, 0, size, size))
            assert result is not None
        plan, new_entry = result
        if self.cache is not None and cache_key and use_cache and new_entry is not None:
            self.cache.put(cache_key, new_entry)
        return plan

    def _plan_in_window(
        self, inputs: PlanInputs, entry: FieldEntry | None, window: Window, fresh: bool = True
    ) -> tuple[Plan, FieldEntry | None] | None:
        """The plan and the field entry it computed (None if reused); None if unreachable here
        (or, with ``fresh`` False, if the cached field does not give this step's plan)."""
        view = _window_view(inputs, window)
        if view is None:
            return None
        start, notes = start_cell(inputs, view)
        choice = None
        if entry is not None and entry.substitute_cell is None:
            choice = _reused_field(inputs, view, start, entry)
        if choice is None:
            target = choose_target(inputs, view, start, notes)
            if target is None:
                return None
            if entry is not None and target.cell is not None and entry.substitute_cell == target.cell:
                choice = _reused_field(inputs, view, target.start, entry, target.substitute)
            if choice is None and not fresh:
                return None
            if choice is None:
                choice = _fresh_field(inputs, view, target)
        if choice.substitute:
            notes.append(choice.substitute)
        return _plan_on_field(inputs, view, choice, notes), choice.entry


# -- the steps of one plan ----------------------------------------------------------------
def _stuck_update(
    state: EpisodeState, pose: Pose, geometry: MapGeometry, collided: bool, options: PlanOptions, repeat: bool
) -> tuple[list[Cell], list[str]]:
    """A forward move that did not move the agent marks collision cells ahead of it; any other
    step adds the way the agent walked since the last plan to its visited path."""
    if repeat:
        return [], []
    if not forward_failed(state, pose, collided, options.collision_threshold_m):
        record_walk(state, pose, geometry)
        return [], []
    marked = mark_collision(state, pose, geometry)
    remember_blocked_move(state)
    state.failed_moves += 1
    return marked, [f"forward move failed: marked {len(marked)} collision cell(s), replanning"]


def _apply_stuck_limits(plan: Plan, state: EpisodeState, options: PlanOptions, count_progress: bool) -> None:
    if plan.status != PlanStatus.MOVING:
        return
    if plan.remaining_m is not None and count_progress:
        state.record_progress(plan.remaining_m, min_gain_m=PROGRESS_M, rebase_m=REBASE_M)
    why = None
    if state.failed_moves > options.max_replans:
        why = (
            f"{state.failed_moves} failed forward moves toward this goal (max_replans {options.max_replans})"
        )
    elif state.plans_without_progress >= options.max_steps_without_progress:
        why = f"no progress toward this goal in {state.plans_without_progress} plans"
    if why:
        plan.status, plan.action = PlanStatus.UNREACHABLE, None
        plan.notes.append(f"goal unreachable: {why}")


def _usable_entry(inputs: PlanInputs, entry: FieldEntry | None) -> FieldEntry | None:
    """The cached field, unless it is of another goal or map, or its window lost the agent."""
    if entry is None or entry.goal_key != inputs.field_key or entry.geometry != inputs.grids.geometry:
        return None  # another goal, or another map (an inline map under the same episode id)
    margin, size = inputs.options.window_margin_cells, inputs.grids.geometry.size_cells
    if (
        not entry.whole_map_fallback
        and margin > 0
        and not keeps_agent_inside(entry.window, inputs.agent, size, margin // 2)
    ):
        return None
    return entry


def _window_for(inputs: PlanInputs) -> Window:
    """Agent and goal bounding box plus a margin (the whole map with no margin)."""
    options, size = inputs.options, inputs.grids.geometry.size_cells
    if options.window_margin_cells == 0:
        return (0, 0, size, size)
    grow = options.window_margin_cells + options.goal_dilation_cells + options.obstacle_dilation_cells
    return plan_window(inputs.agent, inputs.goal_cells, size, grow)


def _window_view(inputs: PlanInputs, window: Window) -> WindowView | None:
    """The window's traversable cells; None if it has none (the whole map then raises)."""
    grids, size = inputs.grids, inputs.grids.geometry.size_cells
    whole = window == (0, 0, size, size)
    trav, walked_only = traversable_in_window(
        grids.obstacle,
        grids.collision,
        inputs.state.collision_cells,
        window,
        inputs.options.obstacle_dilation_cells,
        inputs.state.visited_cells,
    )
    if not trav.any():
        if whole:
            raise ObjnavError(PlannerError.NO_TRAVERSABLE_AREA, "no traversable cell in the map")
        return None
    agent_w = (inputs.agent[0] - window[0], inputs.agent[1] - window[1])
    return WindowView(window, whole, trav, agent_w, walked_only)


def _reused_field(
    inputs: PlanInputs, view: WindowView, start: Cell, entry: FieldEntry, substitute: str | None = None
) -> FieldChoice | None:
    """The cached field, if it still gives this step's plan (see :func:`_reuse`). A field of a
    substitute cell is offered only when this step's :class:`Target` is that same cell."""
    path = _reuse(entry, view.traversable, start, inputs)
    if path is None:
        return None
    seeds_count = int(((entry.field == 0) & entry.traversable).sum())
    return FieldChoice(entry.field, entry.traversable, seeds_count, start, substitute, reused_path=path)


def _reuse(entry: FieldEntry, trav: BoolGrid, start: Cell, inputs: PlanInputs) -> list[Cell] | None:
    """The path on the cached field if that field still gives this step's plan, else None."""
    if not np.isfinite(entry.field[start]) or not entry.traversable[start]:
        return None
    step_cells = inputs.options.step_cells
    path = path_waypoints(entry.field, start, step_cells, MAX_CHECKED_POINTS, inputs.pose.heading_rad)
    version = inputs.grids.version
    same_map = version is not None and version == entry.map_version
    if same_map and inputs.state.collisions_marked == entry.collision_count:
        return path
    return path if field_still_valid(entry, trav, path, step_cells) else None


def _fresh_field(inputs: PlanInputs, view: WindowView, target: Target) -> FieldChoice:
    """The FMM field towards ``target``, over the box it reaches, and its cache entry (none
    through a narrow passage: that field is computed afresh at each step)."""
    if target.narrow is not None:
        fld = distance_field_over(target.narrow, target.seeds, target.reach, target.slow)
        return FieldChoice(fld, target.narrow, int(target.seeds.sum()), target.start)
    trav = view.traversable
    fld = distance_field_over(trav, target.seeds, target.reach)
    grids, options, state = inputs.grids, inputs.options, inputs.state
    # A substitute cell's field is reused only while the substitute stays that cell; its
    # shortcut test's lower bound is the distance to that cell.
    lower_bound = target.goal_distance if target.cell is None else distance_to_mask_cells(target.seeds)
    entry = FieldEntry(
        inputs.field_key,
        view.window,
        trav,
        fld,
        lower_bound,
        grids.version,
        grids.geometry,
        state.collisions_marked,
        whole_map_fallback=view.whole and options.window_margin_cells > 0,
        substitute_cell=target.cell,
    )
    return FieldChoice(fld, trav, int(target.seeds.sum()), target.start, target.substitute, entry)


def _plan_on_field(inputs: PlanInputs, view: WindowView, choice: FieldChoice, notes: list[str]) -> Plan:
    """The plan along ``choice``'s field: reached (stop at an object), or the short-term goal
    and the action toward it."""
    options, pose, fld, start = inputs.options, inputs.pose, choice.field, choice.start
    remaining_m = float(fld[start]) * inputs.grids.geometry.cell_size_m
    path_w = choice.reused_path or path_waypoints(
        fld, start, options.step_cells, max(options.max_path_points, 1), pose.heading_rad
    )
    plan = Plan(
        action=None,
        status=PlanStatus.MOVING,
        short_term_goal=None,
        path=[view.to_map(cell) for cell in path_w[: options.max_path_points]],
        remaining_m=remaining_m,
        agent_cell=inputs.agent,
        start_cell=view.to_map(start),
        goal_cells_used=choice.seeds_count,
        failed_moves=0,
        collision_cells_marked=0,
        recomputed=choice.reused_path is None,
        window=view.window,
        notes=notes,
        field=fld,
        traversable=choice.traversable,
    )
    if remaining_m < options.reach_m:
        if choice.substitute:
            plan.status = PlanStatus.UNREACHABLE
            plan.notes.append("reached the nearest reachable cell: the goal itself is unreachable")
        else:
            plan.status = PlanStatus.REACHED
            plan.action = Action.STOP if inputs.kind == GoalKind.OBJECT else None
        return plan
    stg = short_term_goal(fld, start, options.step_cells, pose.heading_rad)
    plan.short_term_goal = view.to_map(stg)
    r0, c0 = view.window[:2]
    agent_rc = fractional_cell(inputs.grids.geometry, pose)
    agent_local = (agent_rc[0] - r0, agent_rc[1] - c0)
    plan.action = action_toward(agent_local, pose.heading_rad, stg, options.turn_angle_deg)
    if stg != start:
        head_where_a_move_progresses(inputs, view, plan, fld, start, stg, agent_local)
    return plan
