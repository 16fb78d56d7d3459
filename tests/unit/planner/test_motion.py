"""A forward move must bring the agent nearer: the planner's motion-model check, on literal fields
and on a recorded Gibson map where, without it, the agent walked to and fro for 400 steps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import GoalKind, PlanOptions, PlanStatus
from objnav.geometry import MapGeometry
from services.planner.core.motion import (
    best_progress_heading,
    heading_toward,
    landing_rc,
    progresses,
    reachable_headings,
)
from services.planner.core.planner import MapGrids, Planner
from services.planner.core.stuck import EpisodeState
from tests.unit.planner.kinematics import step

TURN = math.radians(30)
DATA = Path(__file__).parent / "data" / "tolstoy_gap.npz"


def test_a_forward_move_lands_one_step_along_its_heading() -> None:
    assert landing_rc((10.0, 10.0), 0.0, 5.0) == pytest.approx((10.0, 15.0))  # east: +col
    assert landing_rc((10.0, 10.0), math.pi / 2, 5.0) == pytest.approx((5.0, 10.0))  # north: -row
    headings = reachable_headings(0.25, TURN)
    assert len(headings) == 12 and headings[0] == (0, 0.25), "the present heading first, then whole turns"
    assert heading_toward(-math.pi / 2, math.radians(-80), TURN) == pytest.approx(math.radians(-90))


def gap_field() -> tuple[np.ndarray, np.ndarray]:
    """Distances along a band (rows 12-13) that runs east from the agent's column; the agent at
    (10, 10) reaches it only through its own cell's column, and a move south overshoots the band
    onto cells with no distance."""
    field = np.full((30, 40), np.inf, np.float32)
    field[12:14, 8:40] = 40.0 - np.arange(8, 40, dtype=np.float32)  # nearer to the east
    field[10:12, 10] = [31.0, 30.5]
    free = np.ones_like(field, bool)
    return field, free


def test_a_move_that_overshoots_the_gap_is_replaced_by_one_that_lands_in_it() -> None:
    field, free = gap_field()
    agent, here = (10.0, 10.0), 31.0
    south = -math.pi / 2
    assert not progresses(field, agent, south, here, 5.0), "south lands at row 15: no distance there"
    heading = best_progress_heading(field, free, agent, south, here, 5.0, TURN)
    assert heading == pytest.approx(math.radians(-30)), "lands at (12.5, 14.3), in the band"
    free[11, 12] = False  # the straight move to it crosses an obstacle
    heading = best_progress_heading(field, free, agent, south, here, 5.0, TURN)
    assert heading == pytest.approx(math.radians(-60))
    free[:, :] = False
    free[10, 10] = True
    assert best_progress_heading(field, free, agent, south, here, 5.0, TURN) is None, "no move progresses"


def recorded_gap() -> tuple[MapGrids, Pose, np.ndarray, EpisodeState]:
    """Tolstoy, chair, episode file-112, step 92 of nearest-frontier with the ground-truth
    detector (a replay at 5aaac75): the planner's inputs then. The agent stands against a wall in
    the mouth of a gap 5-7 cells high that runs down to the east; the frontier lies beyond it.
    Without the check the agent turned south toward a short-term goal 3 cells away, overshot the
    gap, turned back, and walked between those two cells from step 94 to the step limit."""
    data = np.load(DATA)
    size = int(data["size_cells"])
    obstacle = np.unpackbits(data["obstacle_bits"])[: size * size].reshape(size, size).astype(bool)
    grids = MapGrids(obstacle, np.zeros_like(obstacle), MapGeometry(size, 0.05))
    x_m, y_m, heading_rad = (float(v) for v in data["pose"])
    state = EpisodeState(
        visited_cells=[(int(r), int(c)) for r, c in data["visited_cells"]],
        last_pose=tuple(float(v) for v in data["last_pose"]),  # type: ignore[arg-type]
        last_action=Action.MOVE_FORWARD.value,
    )
    return grids, Pose(x_m=x_m, y_m=y_m, heading_rad=heading_rad), data["goal_cells"], state


def test_on_a_recorded_gibson_map_the_agent_turns_to_a_move_that_lands_in_the_gap() -> None:
    grids, pose, goal, state = recorded_gap()
    plan = Planner().plan(grids, pose, GoalKind.FRONTIER, goal, PlanOptions(), state, step=92)
    assert plan.short_term_goal == (322, 553), "3 cells south of the agent at (319, 552)"
    assert plan.action == Action.TURN_RIGHT
    assert any("lands no nearer: heading -30 deg" in n for n in plan.notes), plan.notes


def test_on_a_recorded_gibson_map_the_agent_reaches_the_frontier_beyond_the_gap() -> None:
    # The mapped obstacles stand in for the world. Without the check this takes 45 plans of turning
    # back and forth on this map (and never ended in the simulator); with it, 4.
    grids, pose, goal, state = recorded_gap()
    statuses = []
    collided = False
    for i in range(92, 112):
        plan = Planner().plan(grids, pose, GoalKind.FRONTIER, goal, PlanOptions(), state, collided, step=i)
        statuses.append(plan.status)
        if plan.status != PlanStatus.MOVING:
            break
        assert plan.action is not None
        pose, collided = step(grids.obstacle, grids.geometry, pose, plan.action)
    assert statuses[-1] == PlanStatus.REACHED and len(statuses) <= 10, statuses
