"""The planner core on small literal grids: actions, paths, distances, stuck handling, errors."""

from __future__ import annotations

import math

import numpy as np
import numpy.ma as ma
import pytest
import skfmm

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import GoalKind, PlannerError, PlanOptions, PlanStatus
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from services.planner.core.actions import avoid_blocked_move
from services.planner.core.cache import FieldCache
from services.planner.core.grid import dilate, traversable_mask
from services.planner.core.planner import MapGrids, Plan, Planner
from services.planner.core.policy import action_toward, short_term_goal
from services.planner.core.stuck import EpisodeState, record_walk
from tests.unit.planner.kinematics import step

SIZE = 120
GEO = MapGeometry(SIZE, 0.05)
CENTRE = SIZE // 2


def grids_of(obstacle: np.ndarray, collision: np.ndarray | None = None) -> MapGrids:
    return MapGrids(obstacle, np.zeros_like(obstacle) if collision is None else collision, GEO)


def corridor() -> np.ndarray:
    """A corridor along +x: walls on rows CENTRE-10 and CENTRE+10."""
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[CENTRE - 10, :] = True
    obstacle[CENTRE + 10, :] = True
    return obstacle


def run_episode(
    planner: Planner,
    map_obstacle: np.ndarray,
    world_obstacle: np.ndarray,
    pose: Pose,
    goal: np.ndarray,
    kind: GoalKind = GoalKind.OBJECT,
    options: PlanOptions | None = None,
    max_steps: int = 200,
):
    """Plan and move until the plan is not 'moving'; returns (actions, plans, final pose, state)."""
    state, actions, plans, collided = EpisodeState(), [], [], False
    for _ in range(max_steps):
        plan = planner.plan(
            grids_of(map_obstacle), pose, kind, goal, options or PlanOptions(), state, collided, "ep"
        )
        plans.append(plan)
        if plan.action is None or plan.action == Action.STOP:
            actions.append(plan.action)
            break
        actions.append(plan.action)
        pose, collided = step(world_obstacle, GEO, pose, plan.action)
    return actions, plans, pose, state


def segment_cells(a: tuple[int, int], b: tuple[int, int]) -> list[tuple[int, int]]:
    """The cells a segment crosses, rounded half up (as the planner checks them)."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1]), 1)
    return [
        (math.floor(a[0] + (b[0] - a[0]) * t / n + 0.5), math.floor(a[1] + (b[1] - a[1]) * t / n + 0.5))
        for t in range(n + 1)
    ]


def test_straight_corridor_moves_forward_then_stops_at_the_goal() -> None:
    obstacle = corridor()
    goal = np.array([[CENTRE, CENTRE + 50]])  # 2.5 m ahead along +x
    actions, plans, pose, _ = run_episode(
        Planner(), obstacle, obstacle, Pose(x_m=-2.0, y_m=0.0, heading_rad=0.0), goal
    )
    assert actions[-1] == Action.STOP
    assert set(actions[:-1]) == {Action.MOVE_FORWARD}
    assert plans[-1].status == PlanStatus.REACHED
    # Stopped within 25 cm of the goal region (the goal dilated by 10 cells = 0.5 m).
    goal_x_m = 50 * GEO.cell_size_m
    assert goal_x_m - 0.5 - 0.25 <= pose.x_m <= goal_x_m - 0.5 + 0.01


def test_wall_between_agent_and_goal_path_goes_around_never_through_obstacles() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[CENTRE - 30 : CENTRE + 20, CENTRE] = True  # a wall at x = 0 with a gap at the bottom
    obstacle[CENTRE - 30 : CENTRE - 28, :] = True
    pose = Pose(x_m=-1.0, y_m=0.0, heading_rad=0.0)
    goal = np.array([[CENTRE, CENTRE + 20]])
    plan = Planner().plan(grids_of(obstacle), pose, GoalKind.POINT, goal, PlanOptions(goal_dilation_cells=0))
    assert plan.status == PlanStatus.MOVING
    cells = [c for a, b in zip(plan.path, plan.path[1:], strict=False) for c in segment_cells(a, b)]
    blocked = dilate(obstacle, 3)
    assert not any(blocked[c] for c in cells), "path crosses an obstacle (dilated by the agent's radius)"
    assert max(r for r, _ in cells) > CENTRE + 20, "path goes around the wall's free end"
    assert plan.path[-1] == (CENTRE, CENTRE + 20)
    # The agent walks it to the goal. The thesis's 3-cell margin (15 cm) is less than the
    # body's 18 cm radius, so grazing the wall's end is possible and is recovered from.
    actions, _, _, state = run_episode(
        Planner(), obstacle, obstacle, pose, goal, GoalKind.OBJECT, PlanOptions(goal_dilation_cells=0)
    )
    assert actions[-1] == Action.STOP and state.failed_moves <= 2


def test_goal_behind_the_agent_turns_first() -> None:
    obstacle = corridor()
    goal = np.array([[CENTRE, CENTRE - 40]])
    actions, _, _, _ = run_episode(
        Planner(), obstacle, obstacle, Pose(x_m=1.0, y_m=0.0, heading_rad=0.0), goal
    )
    first_forward = actions.index(Action.MOVE_FORWARD)
    assert first_forward >= 5  # at least 150 of the 180 degrees are turned before moving
    assert all(a in (Action.TURN_LEFT, Action.TURN_RIGHT) for a in actions[:first_forward])
    assert len(set(actions[:first_forward])) == 1, "turns one way, no dithering"
    assert actions[-1] == Action.STOP


def test_collision_marks_cells_and_the_next_plan_avoids_them() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    world = obstacle.copy()
    world[CENTRE - 2 : CENTRE + 3, CENTRE + 8 : CENTRE + 10] = True  # a box the map has not seen
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    goal = np.array([[CENTRE, CENTRE + 40]])
    planner, state = Planner(FieldCache()), EpisodeState()
    options = PlanOptions(goal_dilation_cells=0)
    first = planner.plan(grids_of(obstacle), pose, GoalKind.OBJECT, goal, options, state, False, "ep")
    assert first.action == Action.MOVE_FORWARD
    moved, collided = step(world, GEO, pose, first.action)
    assert collided and moved == pose
    second = planner.plan(grids_of(obstacle), moved, GoalKind.OBJECT, goal, options, state, True, "ep")
    assert second.collision_cells_marked > 0 and state.failed_moves == 1
    marked = set(state.collision_cells)
    assert (CENTRE, CENTRE + 4) in marked  # 4 cells (20 cm) ahead of the agent
    assert second.recomputed, "the cached field crossed the new collision cells"
    assert not any(
        c in marked for a, b in zip(second.path, second.path[1:], strict=False) for c in segment_cells(a, b)
    )
    # Walking on, the agent gets around the box.
    actions, _, _, _ = run_episode(planner, obstacle, world, pose, goal, options=options)
    assert actions[-1] == Action.STOP


def test_a_goal_behind_an_unseen_wall_becomes_unreachable_within_the_replan_bound() -> None:
    obstacle = corridor()
    world = obstacle.copy()
    world[:, CENTRE + 12] = True  # the map never shows this wall across the corridor
    options = PlanOptions(max_replans=4)
    actions, plans, _, state = run_episode(
        Planner(FieldCache()),
        obstacle,
        world,
        Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        np.array([[CENTRE, CENTRE + 40]]),
        options=options,
        max_steps=300,
    )
    assert plans[-1].status == PlanStatus.UNREACHABLE and actions[-1] is None
    assert state.failed_moves <= options.max_replans + 1
    assert any("unreachable" in note for note in plans[-1].notes)


def test_remaining_distance_equals_the_fmm_distance() -> None:
    obstacle = corridor()
    goal = np.array([[CENTRE, CENTRE + 30]])
    options = PlanOptions(goal_dilation_cells=0, obstacle_dilation_cells=0, window_margin_cells=0)
    plan = Planner().plan(
        grids_of(obstacle), Pose(x_m=-1.0, y_m=0.0, heading_rad=0.0), GoalKind.OBJECT, goal, options
    )
    assert plan.remaining_m == pytest.approx(50 * 0.05)  # 20 + 30 cells along a straight line: exact in FMM
    # Around an L-shaped wall: the same value scikit-fmm gives on the same grid.
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[CENTRE - 20 : CENTRE + 20, CENTRE + 5] = True
    obstacle[CENTRE + 20, CENTRE - 20 : CENTRE + 6] = True
    phi = ma.masked_array(np.ones((SIZE, SIZE)), mask=obstacle)
    phi[CENTRE, CENTRE + 15] = 0
    expected = skfmm.distance(phi, dx=1.0)[CENTRE, CENTRE - 5] * 0.05
    plan = Planner().plan(
        grids_of(obstacle),
        Pose(x_m=-0.25, y_m=0.0, heading_rad=0.0),
        GoalKind.OBJECT,
        np.array([[CENTRE, CENTRE + 15]]),
        options,
    )
    assert plan.remaining_m == pytest.approx(expected, rel=1e-5)
    assert plan.remaining_m > 20 * 0.05 + 0.5  # longer than the straight line through the wall


def test_windowed_and_cached_fields_give_the_whole_map_answer() -> None:
    obstacle = corridor()
    goal = np.array([[CENTRE, CENTRE + 30]])
    pose = Pose(x_m=-1.0, y_m=0.3, heading_rad=0.4)
    whole = Planner().plan(
        grids_of(obstacle), pose, GoalKind.OBJECT, goal, PlanOptions(window_margin_cells=0)
    )
    cache = FieldCache()
    windowed = Planner(cache).plan(
        grids_of(obstacle),
        pose,
        GoalKind.OBJECT,
        goal,
        PlanOptions(window_margin_cells=5),
        EpisodeState(),
        cache_key="e",
    )
    assert windowed.window != whole.window
    assert windowed.action == whole.action and windowed.short_term_goal == whole.short_term_goal
    assert windowed.remaining_m == pytest.approx(whole.remaining_m, rel=1e-4)
    # A new obstacle far from the path keeps the cached field; one on the path forces a recompute.
    far = obstacle.copy()
    far[CENTRE + 8, CENTRE - 30] = True
    again = Planner(cache).plan(
        grids_of(far),
        pose,
        GoalKind.OBJECT,
        goal,
        PlanOptions(window_margin_cells=5),
        EpisodeState(),
        cache_key="e",
    )
    assert not again.recomputed and again.action == whole.action
    near = obstacle.copy()
    near[CENTRE - 3 : CENTRE + 4, CENTRE + 10] = True
    blocked = Planner(cache).plan(
        grids_of(near),
        pose,
        GoalKind.OBJECT,
        goal,
        PlanOptions(window_margin_cells=5),
        EpisodeState(),
        cache_key="e",
    )
    assert blocked.recomputed


def test_a_forward_move_that_failed_is_not_tried_again_from_the_same_pose() -> None:
    # The agent stands inside a mapped blob (clutter it squeezed into); the nearest free cell that
    # reaches the goal lies east, behind a wall the blob hides. Heading east fails every time: the
    # band of collision cells it marks lies short of that free cell, so each plan heads east again
    # (Gibson episodes pushed one wall like this for 200 steps).
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[CENTRE - 15 : CENTRE + 16, CENTRE - 14 : CENTRE + 7] = True
    world = np.zeros((SIZE, SIZE), bool)
    world[CENTRE - 3 : CENTRE + 4, CENTRE + 8] = True  # a short wall straight ahead, 0.40 m away
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    actions, plans, end, _ = run_episode(
        Planner(FieldCache()), obstacle, world, pose, np.array([[CENTRE, CENTRE + 40]]), max_steps=60
    )
    tried: list[tuple[float, float, float]] = []
    moved, at = False, pose
    for action in actions:
        if action == Action.MOVE_FORWARD:
            tried.append(
                (round(at.x_m, 3), round(at.y_m, 3), round(math.remainder(at.heading_rad, 2 * math.pi), 3))
            )
        at, collided = (
            step(world, GEO, at, action) if action is not None and action != Action.STOP else (at, False)
        )
        moved |= action == Action.MOVE_FORWARD and not collided
    assert len(tried) == len(set(tried)), "the same forward move was planned twice from one pose"
    assert moved and math.hypot(end.x_m, end.y_m) > 0.2, "the agent got off the spot"
    assert any("failed here" in note for plan in plans for note in plan.notes)
    assert actions[-1] == Action.STOP, "and reached the goal around the wall"


def turns_until_forward(blocked_deg: list[float], goal: tuple[int, int], heading_deg: float) -> list[float]:
    """Headings the agent turns through, on one spot, before it moves forward: each step the
    planner turns the short way towards ``goal`` (its own rule), then the blocked-move rule
    has its say; the last heading is the one it moves in (at most 24 steps)."""
    state = EpisodeState(blocked_moves=[(0.0, 0.0, math.radians(b)) for b in blocked_deg])
    headings = [heading_deg]
    for _ in range(24):
        pose = Pose(x_m=0.0, y_m=0.0, heading_rad=math.radians(headings[-1]))
        action = action_toward((CENTRE, CENTRE), pose.heading_rad, goal, PlanOptions().turn_angle_deg)
        plan = Plan(
            action,
            PlanStatus.MOVING,
            goal,
            [goal],
            0.7,
            (CENTRE, CENTRE),
            (CENTRE, CENTRE),
            1,
            0,
            0,
            False,
            (0, 0, SIZE, SIZE),
        )
        avoid_blocked_move(plan, state, pose, GEO, PlanOptions())
        if plan.action == Action.MOVE_FORWARD:
            return headings
        turn = PlanOptions().turn_angle_deg * (1 if plan.action == Action.TURN_LEFT else -1)
        headings.append(math.remainder(headings[-1] + turn, 360.0))
    raise AssertionError(f"no forward move after 24 turns: {headings}")


def test_an_agent_whose_forward_move_failed_turns_one_way_to_a_free_heading() -> None:
    # Where forward moves failed, the rule turns the agent to the free heading nearest the
    # short-term goal's and moves on; the planner's own turns, taken the short way (or read off a
    # goal half-way between two headings), must not turn it back (Gibson episodes turned left and
    # right on one spot for 100 steps). Goal at 45 deg, half-way between 30 and 60; 30 failed:
    assert turns_until_forward([30], (CENTRE - 10, CENTRE + 10), 30) == [30, 60]
    # Goal at 132 deg; every heading from 120 to -150 failed: the free heading nearest it is
    # 90 deg, and the agent at -120 turns there one way, though the planner would turn right.
    goal_132 = (CENTRE - 9, CENTRE - 8)
    headings = turns_until_forward([120, 150, 180, -150], goal_132, -120)
    assert headings[-1] == 90 and len(headings) == len(set(headings)), headings
    assert turns_until_forward([], goal_132, 120) == [120], "no failed move here: the planner decides"


def walled_room_with_a_narrow_door() -> np.ndarray:
    """A wall across the map at col CENTRE + 10 with a door 5 cells (0.25 m) wide: the 3-cell
    obstacle dilation closes it, though the agent's body (0.36 m across, mapped walls 0.05 m
    thick) passes the real door, wider than the map draws it."""
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[:, CENTRE + 10] = True
    obstacle[CENTRE - 2 : CENTRE + 3, CENTRE + 10] = False
    return obstacle


def walk_through_the_door(planner: Planner, state: EpisodeState, obstacle: np.ndarray) -> Pose:
    """Plan at each pose of a walk east through the door (as the loop does every step)."""
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    for i in range(9):  # 0 .. 2.0 m east, through the door at 0.5 m
        pose = Pose(x_m=0.25 * i, y_m=0.0, heading_rad=0.0)
        planner.plan(
            grids_of(obstacle), pose, GoalKind.POINT, np.array([[CENTRE, CENTRE + 50]]), PlanOptions(), state
        )
    return pose


def test_the_way_the_agent_walked_stays_traversable() -> None:
    # The agent came through a door that its map draws narrower than the dilation allows; planning
    # back to the west, it goes the way it came (SemExp's visited map), where without the walked
    # path the door is closed and the west is unreachable.
    obstacle = walled_room_with_a_narrow_door()
    west = np.array([[CENTRE, CENTRE - 20]])
    state = EpisodeState()
    pose = walk_through_the_door(Planner(), state, obstacle)
    plan = Planner().plan(grids_of(obstacle), pose, GoalKind.POINT, west, PlanOptions(), state)
    assert plan.status == PlanStatus.MOVING and not any("unreachable" in n for n in plan.notes), plan.notes
    assert any(c[1] == CENTRE + 10 and abs(c[0] - CENTRE) <= 2 for c in plan.path), "through the door"
    assert plan.remaining_m == pytest.approx(2.0 + 1.0 - 0.5, abs=0.3)  # back to the goal region
    no_squeeze = PlanOptions(narrow_dilation_cells=3)  # the narrow-passage fallback off
    fresh = Planner().plan(grids_of(obstacle), pose, GoalKind.POINT, west, no_squeeze, EpisodeState())
    assert any("unreachable" in n for n in fresh.notes), "the door is closed without the walked path"


def test_a_door_the_map_draws_too_narrow_is_squeezed_through_keeping_the_margin_elsewhere() -> None:
    # No walked path yet: at the agent's radius the door is shut, around obstacles grown by one
    # cell it is open. The plan goes through it (a note says so) and keeps its 3-cell margin from
    # the wall everywhere but in the doorway.
    obstacle = walled_room_with_a_narrow_door()
    goal = np.array([[CENTRE, CENTRE + 40]])
    pose = Pose(x_m=0.0, y_m=-1.0, heading_rad=0.0)  # 20 cells south of the door's line
    plan = Planner().plan(grids_of(obstacle), pose, GoalKind.OBJECT, goal, PlanOptions(), EpisodeState())
    assert plan.status == PlanStatus.MOVING and any("narrow passage" in n for n in plan.notes), plan.notes
    assert not any("unreachable" in n for n in plan.notes)
    assert any(c[1] == CENTRE + 10 and abs(c[0] - CENTRE) <= 2 for c in plan.path), "through the door"
    away = [c for c in plan.path if abs(c[1] - (CENTRE + 10)) > 4]
    assert away and all(abs(c[1] - (CENTRE + 10)) > 3 for c in away)
    off = Planner().plan(
        grids_of(obstacle), pose, GoalKind.OBJECT, goal, PlanOptions(narrow_dilation_cells=3), EpisodeState()
    )
    assert any("goal unreachable from the agent" in n for n in off.notes)


def test_a_door_that_failed_moves_shut_is_not_squeezed_through() -> None:
    obstacle = walled_room_with_a_narrow_door()
    collision = np.zeros_like(obstacle)
    collision[CENTRE - 2 : CENTRE + 3, CENTRE + 9] = True  # forward moves failed in the doorway
    plan = Planner().plan(
        grids_of(obstacle, collision),
        Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        GoalKind.OBJECT,
        np.array([[CENTRE, CENTRE + 40]]),
        PlanOptions(),
        EpisodeState(),
    )
    assert any("goal unreachable from the agent" in n for n in plan.notes)
    assert not any("narrow passage" in n for n in plan.notes)


def test_a_failed_move_closes_the_walked_path() -> None:
    # Collision cells (a move that failed there) win over the walked path: the door is shut.
    obstacle = walled_room_with_a_narrow_door()
    state = EpisodeState()
    pose = walk_through_the_door(Planner(), state, obstacle)
    collision = np.zeros_like(obstacle)
    collision[:, CENTRE + 10] = True
    plan = Planner().plan(
        grids_of(obstacle, collision),
        pose,
        GoalKind.POINT,
        np.array([[CENTRE, CENTRE - 20]]),
        PlanOptions(),
        state,
    )
    assert any("unreachable" in n for n in plan.notes)


def test_a_pose_jump_draws_no_walked_path() -> None:
    geometry = MapGeometry(SIZE, 0.05)
    state = EpisodeState(last_pose=(0.0, 0.0, 0.0))
    record_walk(state, Pose(x_m=3.0, y_m=0.0, heading_rad=0.0), geometry)
    assert state.visited_cells == [], "a jump of 3 m: no walk"
    state = EpisodeState(last_pose=(0.0, 0.0, 0.0))
    record_walk(state, Pose(x_m=0.25, y_m=0.0, heading_rad=0.0), geometry)
    assert state.visited_cells == [(CENTRE, CENTRE + i) for i in range(6)]


def test_agent_standing_in_an_obstacle_plans_from_the_nearest_free_cell() -> None:
    obstacle = corridor()
    obstacle[CENTRE, CENTRE] = True  # mapping noise under the agent
    plan = Planner().plan(
        grids_of(obstacle),
        Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        GoalKind.OBJECT,
        np.array([[CENTRE, CENTRE + 40]]),
        PlanOptions(),
    )
    assert plan.status == PlanStatus.MOVING and plan.start_cell != plan.agent_cell
    # The nearest cell outside the disk of radius 3 around the noise cell: offset (1, 3).
    assert math.dist(plan.start_cell, plan.agent_cell) == pytest.approx(math.sqrt(10))
    assert any("agent in obstacle" in note for note in plan.notes)


def test_goal_inside_an_obstacle_block_plans_to_the_nearest_traversable_cell() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[CENTRE - 20 : CENTRE + 21, CENTRE + 15 : CENTRE + 56] = True  # nearest free side: -x
    plan = Planner().plan(
        grids_of(obstacle),
        Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        GoalKind.OBJECT,
        np.array([[CENTRE, CENTRE + 30]]),
        PlanOptions(goal_dilation_cells=3),
    )
    assert plan.status == PlanStatus.MOVING and plan.action == Action.MOVE_FORWARD
    assert any("goal region has no traversable cell" in note for note in plan.notes)


def test_disconnected_goal_heads_to_the_nearest_reachable_cell_then_reports_unreachable() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[:, CENTRE + 20] = True  # a wall through the whole map
    goal = np.array([[CENTRE, CENTRE + 40]])
    actions, plans, pose, _ = run_episode(
        Planner(FieldCache()), obstacle, obstacle, Pose(x_m=0.0, y_m=0.0, heading_rad=0.0), goal
    )
    assert any("goal unreachable from the agent" in note for note in plans[0].notes)
    assert plans[-1].status == PlanStatus.UNREACHABLE and actions[-1] is None
    assert pose.x_m > 0.5  # it walked up to the wall first


def test_a_cut_off_goal_reuses_the_field_of_its_nearest_reachable_cell_and_plans_as_without_cache() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[:, CENTRE + 20] = True  # a wall through the whole map
    goal = np.array([[CENTRE, CENTRE + 40]])
    start = Pose(x_m=0.0, y_m=0.0, heading_rad=math.pi / 2)  # turns first, then walks to the wall
    cached = run_episode(Planner(FieldCache()), obstacle, obstacle, start, goal)
    uncached = run_episode(Planner(), obstacle, obstacle, start, goal)
    assert cached[0] == uncached[0]  # the same actions
    assert [p.notes for p in cached[1]] == [p.notes for p in uncached[1]]
    assert all("goal unreachable from the agent" in " ".join(p.notes) for p in cached[1])
    assert cached[1][-1].status == PlanStatus.UNREACHABLE
    recomputed = sum(p.recomputed for p in cached[1])
    assert recomputed == 1 and len(cached[1]) > 5  # one field for the whole walk to the wall
    assert all(p.recomputed for p in uncached[1])


def test_a_cut_off_goal_that_becomes_reachable_is_planned_to_again() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    obstacle[:, CENTRE + 20] = True
    goal = np.array([[CENTRE, CENTRE + 40]])
    cache, state, pose = FieldCache(), EpisodeState(), Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    planner, options = Planner(cache), PlanOptions()
    first = planner.plan(grids_of(obstacle), pose, GoalKind.OBJECT, goal, options, state, cache_key="e")
    assert first.status == PlanStatus.MOVING and "goal unreachable" in " ".join(first.notes)
    opened = obstacle.copy()
    opened[CENTRE - 8 : CENTRE + 9, CENTRE + 20] = False  # a door in the wall, on the way
    second = planner.plan(grids_of(opened), pose, GoalKind.OBJECT, goal, options, state, cache_key="e")
    assert second.recomputed and not any("unreachable" in note for note in second.notes)
    assert second.remaining_m is not None and second.remaining_m < 2.0  # through the door, 40 cells


def test_reaching_a_frontier_reports_reached_without_stopping() -> None:
    obstacle = corridor()
    plan = Planner().plan(
        grids_of(obstacle),
        Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        GoalKind.FRONTIER,
        np.array([[CENTRE, CENTRE + 12]]),
        PlanOptions(),
    )
    assert plan.status == PlanStatus.REACHED and plan.action is None
    obj = Planner().plan(
        grids_of(obstacle),
        Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        GoalKind.OBJECT,
        np.array([[CENTRE, CENTRE + 12]]),
        PlanOptions(),
    )
    assert obj.status == PlanStatus.REACHED and obj.action == Action.STOP


@pytest.mark.parametrize(
    ("pose", "goal", "code"),
    [
        (Pose(x_m=10.0, y_m=0.0, heading_rad=0.0), [[CENTRE, CENTRE]], PlannerError.POSE_OUTSIDE_MAP),
        (Pose(x_m=0.0, y_m=0.0, heading_rad=0.0), [[CENTRE, SIZE]], PlannerError.GOAL_OUTSIDE_MAP),
        (Pose(x_m=0.0, y_m=0.0, heading_rad=0.0), [[-1, 3]], PlannerError.GOAL_OUTSIDE_MAP),
    ],
)
def test_bad_input_is_a_typed_error_and_leaves_the_state_unchanged(
    pose: Pose, goal: list, code: PlannerError
) -> None:
    state = EpisodeState(last_action="move_forward", last_pose=(0.0, 0.0, 0.0), failed_moves=2)
    before = state.to_json()
    with pytest.raises(ObjnavError) as err:
        Planner().plan(
            grids_of(corridor()), pose, GoalKind.OBJECT, np.array(goal), PlanOptions(), state, True
        )
    assert err.value.code == code and err.value.status == 422
    assert state.to_json() == before


def test_a_map_without_traversable_cells_is_a_typed_error() -> None:
    with pytest.raises(ObjnavError) as err:
        Planner().plan(
            grids_of(np.ones((SIZE, SIZE), bool)),
            Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
            GoalKind.OBJECT,
            np.array([[CENTRE, CENTRE + 5]]),
            PlanOptions(),
        )
    assert err.value.code == PlannerError.NO_TRAVERSABLE_AREA


def test_traversable_is_obstacles_dilated_by_a_disk() -> None:
    obstacle = np.zeros((11, 11), bool)
    obstacle[5, 5] = True
    blocked = dilate(obstacle, 3)
    assert blocked.sum() == 29  # the disk of radius 3, as skimage.morphology.disk(3)
    assert blocked[5, 2] and blocked[2, 5] and blocked[3, 3] and not blocked[3, 2]
    assert not traversable_mask(obstacle, np.zeros_like(obstacle), 3)[5, 5 - 3]
    collision = np.zeros_like(obstacle)
    collision[0, 0] = True
    assert not traversable_mask(obstacle, collision, 3)[0, 0]


def test_agent_in_a_wall_next_to_a_closed_pocket_steps_out_to_the_side_that_reaches_the_goal() -> None:
    obstacle = np.zeros((SIZE, SIZE), bool)
    top, left, side = CENTRE - 7, CENTRE - 14, 15  # a closed box whose right wall is 2 cells thick
    obstacle[top : top + side, left : left + side] = True
    obstacle[top + 2 : top + side - 2, left + 2 : left + side - 2] = False
    agent_col = left + side - 2  # the wall's inner layer: the pocket inside is nearer than the outside
    pose = Pose(x_m=(agent_col - CENTRE) * GEO.cell_size_m, y_m=0.0, heading_rad=0.0)
    plan = Planner().plan(
        grids_of(obstacle), pose, GoalKind.OBJECT, np.array([[CENTRE, CENTRE + 40]]), PlanOptions()
    )
    assert plan.status == PlanStatus.MOVING and plan.action == Action.MOVE_FORWARD
    assert plan.start_cell[1] > left + side, "planned from outside the box"
    assert any("reaches the goal" in note for note in plan.notes)


def test_progress_count_restarts_when_the_map_makes_the_goal_farther() -> None:
    state = EpisodeState()
    for remaining in (5.0, 4.9, 4.99, 4.98):
        state.record_progress(remaining, min_gain_m=0.05, rebase_m=1.0)
    assert state.best_remaining_m == 4.9 and state.plans_without_progress == 2
    state.record_progress(9.0, min_gain_m=0.05, rebase_m=1.0)  # a wall found on the way
    assert state.best_remaining_m == 9.0 and state.plans_without_progress == 0


def test_no_progress_for_too_long_makes_the_goal_unreachable() -> None:
    obstacle = corridor()
    planner, state = Planner(), EpisodeState()
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=math.pi)  # facing away; its turns never take effect
    options = PlanOptions(max_steps_without_progress=10)
    goal = np.array([[CENTRE, CENTRE + 40]])
    plans = [planner.plan(grids_of(obstacle), pose, GoalKind.OBJECT, goal, options, state) for _ in range(12)]
    assert all(p.action in (Action.TURN_LEFT, Action.TURN_RIGHT) for p in plans[:10])
    assert [p.status for p in plans[:10]] == [PlanStatus.MOVING] * 10
    assert plans[-1].status == PlanStatus.UNREACHABLE and plans[-1].action is None
    assert state.failed_moves == 0 and any("no progress" in n for n in plans[-1].notes)


def test_planning_on_any_window_gives_the_whole_map_action() -> None:
    rng = np.random.default_rng(3)
    obstacle = np.zeros((SIZE, SIZE), bool)
    for row, col in rng.integers(10, SIZE - 10, size=(25, 2)):
        obstacle[row : row + 3, col : col + 8] = True
    free = np.argwhere(~dilate(obstacle, 4))
    goal = np.array([[CENTRE + 25, CENTRE + 30]])
    disagreements = []
    for row, col in free[rng.choice(len(free), 60, replace=False)]:
        x_m, y_m = GEO.xy_of(row, col)
        pose = Pose(x_m=x_m, y_m=y_m, heading_rad=float(rng.uniform(-math.pi, math.pi)))
        whole = Planner().plan(
            grids_of(obstacle), pose, GoalKind.POINT, goal, PlanOptions(window_margin_cells=0)
        )
        for margin in (3, 7):
            part = Planner().plan(
                grids_of(obstacle), pose, GoalKind.POINT, goal, PlanOptions(window_margin_cells=margin)
            )
            if part.window != whole.window and part.remaining_m == pytest.approx(whole.remaining_m, abs=1e-3):
                same = (part.action, part.short_term_goal) == (whole.action, whole.short_term_goal)
                disagreements += [] if same else [(row, col, margin)]
    assert not disagreements


def test_short_term_goal_does_not_depend_on_where_the_window_starts() -> None:
    # The best cell from (6, 6) lies at offset (3, 4); the segment's middle point is
    # (7.5, 8). One blocked cell at (7, 8): whether the segment touches it must not depend
    # on the parity of the window's offset (rounding halves to even would).
    rows, cols = np.mgrid[0:13, 0:13]
    field = np.hypot(rows - 36.0, cols - 46.0).astype(np.float32)  # toward a point along (3, 4)
    field[7, 8] = np.inf
    picks = set()
    for d_row, d_col in ((0, 0), (0, 1), (1, 0), (1, 1)):
        shifted = np.full((15, 15), np.float32(500.0))
        shifted[d_row : d_row + 13, d_col : d_col + 13] = field
        stg = short_term_goal(shifted, (6 + d_row, 6 + d_col), 5)
        picks.add((stg[0] - d_row, stg[1] - d_col))
    assert picks == {(9, 10)}


def test_a_second_plan_for_the_same_step_does_not_count_the_failed_move_twice() -> None:
    obstacle = corridor()
    planner, state = Planner(), EpisodeState()
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    goal = np.array([[CENTRE, CENTRE + 40]])
    first = planner.plan(grids_of(obstacle), pose, GoalKind.OBJECT, goal, PlanOptions(), state, False, step=0)
    assert first.action == Action.MOVE_FORWARD
    blocked = planner.plan(
        grids_of(obstacle), pose, GoalKind.OBJECT, goal, PlanOptions(), state, True, step=1
    )
    marked = list(state.collision_cells)
    retry = planner.plan(grids_of(obstacle), pose, GoalKind.OBJECT, goal, PlanOptions(), state, True, step=1)
    assert blocked.failed_moves == retry.failed_moves == 1 and state.collision_cells == marked
    assert (retry.action, retry.short_term_goal) == (blocked.action, blocked.short_term_goal)


def test_a_cached_field_of_another_map_size_is_not_reused() -> None:
    cache, state = FieldCache(), EpisodeState()
    goal = np.array([[CENTRE, CENTRE + 30]])
    pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    Planner(cache).plan(
        grids_of(corridor()), pose, GoalKind.OBJECT, goal, PlanOptions(), state, cache_key="e"
    )
    small = MapGrids(np.zeros((80, 80), bool), np.zeros((80, 80), bool), MapGeometry(80, 0.05))
    plan = Planner(cache).plan(
        small, pose, GoalKind.OBJECT, np.array([[40, 70]]), PlanOptions(), EpisodeState(), cache_key="e"
    )
    assert plan.recomputed and plan.action == Action.MOVE_FORWARD


def test_an_agent_inside_the_grown_obstacles_plans_from_where_it_stands_not_behind_a_wall() -> None:
    # A corridor 8 cells wide that the map draws with walls 2 cells thick: around obstacles grown by
    # the agent's radius it is closed, and the nearest free cell lies across a wall. Planning from
    # that cell pushed the agent into the wall until the goal was unreachable; planning from its own
    # cell around obstacles grown by one cell takes it out of the corridor's open end and round.
    world = np.zeros((SIZE, SIZE), bool)
    world[CENTRE - 12 : CENTRE + 11, CENTRE] = True
    world[CENTRE - 12 : CENTRE + 11, CENTRE + 9] = True
    world[CENTRE - 12, CENTRE : CENTRE + 10] = True
    mapped = world.copy()
    mapped[CENTRE - 12 : CENTRE + 11, CENTRE + 1] = True
    mapped[CENTRE - 12 : CENTRE + 11, CENTRE + 8] = True
    mapped[CENTRE - 11, CENTRE : CENTRE + 10] = True
    pose = Pose(x_m=0.225, y_m=0.3, heading_rad=math.pi)  # mid-corridor, 6 cells north of the centre
    goal = np.array([[CENTRE - 6, CENTRE - 25]])  # west of the corridor's west wall
    _, plans, _, _ = run_episode(Planner(), mapped, world, pose, goal, kind=GoalKind.POINT)
    assert any("planning from where it stands" in n for n in plans[0].notes), plans[0].notes
    assert plans[0].start_cell == plans[0].agent_cell, "its own cell, not one across a wall"
    assert plans[-1].status == PlanStatus.REACHED, [p.notes for p in plans[-3:]]
