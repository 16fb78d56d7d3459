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

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import GoalKind, PlannerError, PlanOptions, PlanStatus
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry, grid_heading_rad, wrap_angle_rad
from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.cache import FieldCache, FieldEntry, field_still_valid
from services.planner.core.field import component_labels, distance_field_over, reached_by
from services.planner.core.grid import (
    Cell,
    dilate,
    distance_to_mask_cells,
    nearest_cell,
)
from services.planner.core.motion import best_progress_heading, heading_toward, progresses
from services.planner.core.policy import action_toward, path_waypoints, short_term_goal
from services.planner.core.stuck import (
    SAME_HEADING_RAD,
    EpisodeState,
    blocked_headings,
    forward_failed,
    free_heading,
    mark_collision,
    record_walk,
    remember_blocked_move,
)
from services.planner.core.window import (
    Window,
    argmin_where,
    keeps_agent_inside,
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


@dataclass(frozen=True)
class PlanInputs:
    """One checked plan request: what every step of :meth:`Planner.plan` reads. ``state`` is
    the working copy of the episode's stuck state (committed only when the plan succeeds)."""

    grids: MapGrids
    pose: Pose
    agent: Cell
    kind: GoalKind
    goal_cells: npt.NDArray[np.int64]
    field_key: str
    options: PlanOptions
    state: EpisodeState


@dataclass(frozen=True)
class WindowView:
    """The window a plan is made in: its box in map cells and its traversable cells."""

    window: Window
    whole: bool
    traversable: BoolGrid
    agent: Cell
    """The agent's cell in window coordinates."""
    walked_only: BoolGrid
    """Traversable cells only the agent's walked path opens (the dilated obstacles cover them)."""

    def to_map(self, cell: Cell) -> Cell:
        return cell[0] + self.window[0], cell[1] + self.window[1]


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
        start, notes = _start_cell(inputs, view)
        choice = None
        if entry is not None and entry.substitute_cell is None:
            choice = _reused_field(inputs, view, start, entry)
        if choice is None:
            target = _target(inputs, view, start, notes)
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


def avoid_blocked_move(
    plan: Plan, state: EpisodeState, pose: Pose, geometry: MapGeometry, options: PlanOptions
) -> None:
    """Where a forward move already failed from this pose (the agent pressed against something the
    map does not hold, e.g. planning from the nearest free cell with the agent inside an obstacle),
    this rule, not the planner's, turns the agent: to the heading nearest the short-term goal's in
    which no move failed here, then forward, instead of trying the same move again (it fails again:
    the world has not changed). It decides every action at such a pose, not only those into a failed
    move: its target stays put while the agent turns on the spot, where the planner's shorter way
    round (or its reading of a goal half-way between two headings) turns back into the failed move,
    and the two rules taking turns would turn the agent to and fro."""
    if plan.status != PlanStatus.MOVING or plan.action is None or plan.short_term_goal is None:
        return
    blocked = blocked_headings(state, pose)
    if not blocked:
        return
    row, col = _fractional_cell(geometry, pose)
    d_row, d_col = plan.short_term_goal[0] - row, plan.short_term_goal[1] - col
    desired = grid_heading_rad(d_row, d_col) if (d_row, d_col) != (0, 0) else pose.heading_rad
    turn_rad = math.radians(options.turn_angle_deg)
    heading = free_heading(pose.heading_rad, desired, blocked, turn_rad)
    if heading is None:
        plan.status, plan.action = PlanStatus.UNREACHABLE, None
        plan.notes.append("goal unreachable: a forward move failed from here in every heading")
        return
    plan.action = action_to_heading(pose.heading_rad, heading)
    failed = ", ".join(f"{math.degrees(b):.0f}" for b in sorted(blocked))
    plan.notes.append(
        f"forward moves failed here heading {failed} deg: heading {math.degrees(heading):.0f} deg"
    )


def action_to_heading(heading_rad: float, target_rad: float) -> Action:
    """Forward if ``target_rad`` is the present heading, else one turn the shorter way toward it."""
    turn = wrap_angle_rad(target_rad - heading_rad)
    if abs(turn) < SAME_HEADING_RAD:
        return Action.MOVE_FORWARD
    return Action.TURN_LEFT if turn > 0 else Action.TURN_RIGHT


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


def _start_cell(inputs: PlanInputs, view: WindowView) -> tuple[Cell, list[str]]:
    """The agent's cell, or (the agent inside an obstacle) the nearest free one, with a note."""
    if view.traversable[view.agent]:
        return view.agent, []
    start = nearest_cell(view.traversable, view.agent)
    assert start is not None
    away_m = math.dist(start, view.agent) * inputs.grids.geometry.cell_size_m
    note = f"agent in obstacle: used nearest free cell {list(view.to_map(start))} ({away_m:.2f} m away)"
    return start, [note]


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


def _goal_region(inputs: PlanInputs, view: WindowView) -> BoolGrid:
    """The goal cells dilated (thesis: a disk of 10 cells), in the window."""
    region = np.zeros(view.traversable.shape, bool)
    r0, c0 = view.window[:2]
    region[inputs.goal_cells[:, 0] - r0, inputs.goal_cells[:, 1] - c0] = True
    return dilate(region, inputs.options.goal_dilation_cells)


def _single_seed(like: BoolGrid, cell: Cell) -> BoolGrid:
    seeds = np.zeros_like(like)
    seeds[cell] = True
    return seeds


@dataclass(frozen=True)
class Target:
    """What a fresh field is computed towards, decided before any FMM run (see
    :mod:`services.planner.core.field`): the seeds, the start cell, the cells the field will
    reach, and, for a substitute goal, its cell and the note that says why."""

    seeds: BoolGrid
    start: Cell
    reach: BoolGrid
    goal_distance: Float32Grid
    """Euclidean distance (cells) to the goal region: the cache's lower bound."""
    substitute: str | None = None
    cell: Cell | None = None
    """The substitute cell (window cells), or None when the seeds are the goal region's."""
    narrow: BoolGrid | None = None
    """Through a narrow passage: the traversable cells around obstacles grown by
    ``narrow_dilation_cells`` (replacing the view's), or None."""
    slow: BoolGrid | None = None
    """Of ``narrow``, the cells the agent-radius obstacles cover: crossed at a cost."""


def _target(inputs: PlanInputs, view: WindowView, start: Cell, notes: list[str]) -> Target | None:
    """The goal region's traversable cells, or a substitute goal (the nearest traversable cell
    to the region, or the nearest cell the agent can reach); None if the goal is cut off in the
    window. From connected components only: no FMM runs here."""
    trav, cell_m = view.traversable, inputs.grids.geometry.cell_size_m
    region = _goal_region(inputs, view)
    seeds = region & trav
    goal_distance = distance_to_mask_cells(region)
    substitute: str | None = None
    cell: Cell | None = None
    if not seeds.any():
        cell = argmin_where(goal_distance, trav)
        seeds = _single_seed(trav, cell)
        substitute = (
            f"goal region has no traversable cell: planning to the nearest one {list(view.to_map(cell))}, "
            f"{goal_distance[cell] * cell_m:.2f} m from the goal region"
        )
    labels = component_labels(trav)
    reach = reached_by(labels, seeds)
    moved_start = start != view.agent  # :func:`_start_cell` noted the nearest free cell
    if moved_start or (not reach[start] and bool(view.walked_only[view.agent])):
        # Inside the obstacles grown by the agent's radius (its nearest free cell may lie behind a
        # wall), or on a walked path that does not lead out: where the agent's own cell is free
        # around obstacles grown less, plan from it through the narrow cells, at a cost.
        from_agent = _narrow_target(inputs, view, region, goal_distance, notes, from_agent=True)
        if from_agent is not None:
            return from_agent
    if not reach[start] and (moved_start or bool(view.walked_only[view.agent])):
        # Else: the nearest free cell is cut off (a pocket behind the noise), or the walked path
        # does not lead out: try the nearest free cell that does reach the goal.
        near = nearest_cell(reach, view.agent)
        if near is not None and math.dist(near, view.agent) <= ESCAPE_CELLS:
            start = near
            note = (
                f"agent in obstacle: used nearest free cell that reaches the goal {list(view.to_map(start))} "
                f"({math.dist(near, view.agent) * cell_m:.2f} m away)"
            )
            if moved_start:
                notes[-1] = note
            else:
                notes.append(note)
    if not reach[start]:
        if not view.whole:
            return None
        narrow = _narrow_target(inputs, view, region, goal_distance, notes)
        if narrow is not None:
            return narrow
        reach = labels == labels[start]
        cell = argmin_where(goal_distance, reach)
        seeds = _single_seed(trav, cell)
        substitute = (
            "goal unreachable from the agent: planning to the nearest reachable cell "
            f"{list(view.to_map(cell))}, "
            f"{goal_distance[cell] * cell_m:.2f} m from the goal region"
        )
    return Target(seeds, start, reach, goal_distance, substitute, cell)


def _narrow_target(
    inputs: PlanInputs,
    view: WindowView,
    region: BoolGrid,
    goal_distance: Float32Grid,
    notes: list[str],
    from_agent: bool = False,
) -> Target | None:
    """The goal through a narrow passage: reachable around obstacles grown by
    ``narrow_dilation_cells`` (a door the map draws too narrow), else None. The cells only that
    opens cost :data:`SLOW_COST` each, so the path keeps the agent's margin wherever it can.
    ``from_agent``: only from the agent's own cell (free at that dilation), none nearby."""
    options, grids, state = inputs.options, inputs.grids, inputs.state
    if options.narrow_dilation_cells >= options.obstacle_dilation_cells:
        return None
    trav, _ = traversable_in_window(
        grids.obstacle,
        grids.collision,
        state.collision_cells,
        view.window,
        options.narrow_dilation_cells,
        state.visited_cells,
    )
    if from_agent and not trav[view.agent]:
        return None
    start = view.agent if trav[view.agent] else nearest_cell(trav, view.agent)
    seeds = region & trav
    if start is None or not seeds.any() or math.dist(start, view.agent) > ESCAPE_CELLS:
        return None
    reach = reached_by(component_labels(trav), seeds)
    if not reach[start]:
        return None
    notes[:] = [note for note in notes if not note.startswith("agent in obstacle")]
    margin_m = options.narrow_dilation_cells * inputs.grids.geometry.cell_size_m
    if from_agent:
        notes.append(
            "agent inside the obstacles grown by its radius: planning from where it stands, around "
            f"obstacles grown by {margin_m:.2f} m"
        )
    else:
        notes.append(
            "goal reachable only through a narrow passage: planning around obstacles grown by "
            f"{margin_m:.2f} m"
        )
    return Target(seeds, start, reach, goal_distance, narrow=trav, slow=trav & ~view.traversable)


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
    agent_rc = _fractional_cell(inputs.grids.geometry, pose)
    agent_local = (agent_rc[0] - r0, agent_rc[1] - c0)
    plan.action = action_toward(agent_local, pose.heading_rad, stg, options.turn_angle_deg)
    if stg != start:
        _head_where_a_move_progresses(inputs, view, plan, fld, start, stg, agent_local)
    return plan


def _head_where_a_move_progresses(
    inputs: PlanInputs,
    view: WindowView,
    plan: Plan,
    fld: Float32Grid,
    start: Cell,
    stg: Cell,
    agent_local: tuple[float, float],
) -> None:
    """Where the forward move toward the short-term goal would land no nearer the goal (it
    overshoots a gap the short-term goal lies in), turn to, and move in, the heading whose forward
    move lands nearest instead (:mod:`services.planner.core.motion`). The test reads only the
    agent's position and its heading lattice, so turning on the spot keeps the same answer."""
    options, pose = inputs.options, inputs.pose
    turn_rad = math.radians(options.turn_angle_deg)
    forward_cells = options.forward_step_m / inputs.grids.geometry.cell_size_m
    direction = grid_heading_rad(stg[0] - agent_local[0], stg[1] - agent_local[1])
    toward = heading_toward(pose.heading_rad, direction, turn_rad)
    here = float(fld[start])
    if progresses(fld, agent_local, toward, here, forward_cells):
        return
    grids, state = inputs.grids, inputs.state
    dilation = min(options.narrow_dilation_cells, options.obstacle_dilation_cells)
    free, _ = traversable_in_window(
        grids.obstacle, grids.collision, state.collision_cells, view.window, dilation, state.visited_cells
    )
    heading = best_progress_heading(fld, free, agent_local, pose.heading_rad, here, forward_cells, turn_rad)
    if heading is None:
        return
    plan.action = action_to_heading(pose.heading_rad, heading)
    plan.notes.append(
        f"a forward move toward the short-term goal lands no nearer: heading {math.degrees(heading):.0f} deg"
    )


def _fractional_cell(geometry: MapGeometry, pose: Pose) -> tuple[float, float]:
    row0, col0 = geometry.origin_cell
    return row0 - pose.y_m / geometry.cell_size_m, col0 + pose.x_m / geometry.cell_size_m
