"""Rules that correct the action the distance field gives: a forward move that already failed from
this pose is not tried again (:func:`avoid_blocked_move`), and a forward move must land nearer the
goal (:func:`head_where_a_move_progresses`, on :mod:`services.planner.core.motion`)."""

from __future__ import annotations

import math

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import PlanOptions, PlanStatus
from objnav.geometry import MapGeometry, grid_heading_rad, wrap_angle_rad
from objnav.grids import Float32Grid
from services.planner.core.grid import Cell
from services.planner.core.inputs import Plan, PlanInputs, WindowView, fractional_cell
from services.planner.core.motion import best_progress_heading, heading_toward, progresses
from services.planner.core.stuck import SAME_HEADING_RAD, EpisodeState, blocked_headings, free_heading
from services.planner.core.window import traversable_in_window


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
    row, col = fractional_cell(geometry, pose)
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


def head_where_a_move_progresses(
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
