"""Navigable grid, collisions, geodesic distances, view points, success and SPL on literal grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from objnav.contracts.common import Action
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core import episode as ep
from services.sim.core.agent import AgentState, act, episode_pose
from services.sim.core.geodesic import (
    below_sight,
    distance_at,
    footprint_mask,
    geodesic_field,
    sight_passable,
    view_points,
)
from services.sim.core.meshes import Part
from services.sim.core.navgrid import GridFrame, NavGrid, build_navgrid, from_masks
from services.sim.core.scene import OrientedBox, Scene, SceneObject

CELL = 0.05


def open_room(rows: int = 80, cols: int = 80) -> NavGrid:
    """An empty 4 m x 4 m room (x 0..4, y 0..4) with a one-cell wall ring, agent radius 0."""
    free = np.zeros((rows, cols), bool)
    free[1:-1, 1:-1] = True
    return from_masks(GridFrame(0.0, rows * CELL, (rows, cols)), np.ones_like(free), ~free, 0.0)


def test_grid_frame_round_trip() -> None:
    frame = GridFrame(-1.0, 2.0, (60, 60))
    row, col = frame.cell_of(0.52, 0.27)
    x, y = frame.xy_of(row, col)
    assert abs(x - 0.52) <= CELL / 2 and abs(y - 0.27) <= CELL / 2
    assert (row, col) == (34, 30)


def test_erosion_keeps_agent_radius_from_obstacles() -> None:
    floor = np.ones((40, 40), bool)
    obstacle = np.zeros_like(floor)
    obstacle[:, 20] = True
    nav = from_masks(GridFrame(0.0, 2.0, (40, 40)), floor, obstacle, 0.18)
    # cell centres 0.20 m from the obstacle column's centre (4 cells) are navigable, 0.15 m are not
    assert nav.navigable[10, 16] and not nav.navigable[10, 17]
    assert nav.navigable[10, 24] and not nav.navigable[10, 23]


def test_walking_into_a_wall_does_not_move_the_agent() -> None:
    nav = open_room()
    state = AgentState(3.85, 2.0, 0.0)  # facing +x, the wall ring starts at x = 3.95
    moved, collided = act(nav, state, Action.MOVE_FORWARD)
    assert collided and moved == state
    free_move, collided = act(nav, AgentState(2.0, 2.0, 0.0), Action.MOVE_FORWARD)
    assert not collided and free_move.x_m == pytest.approx(2.25) and free_move.y_m == pytest.approx(2.0)


def test_turns_and_tilt() -> None:
    nav = open_room()
    s = AgentState(2.0, 2.0, 0.0)
    assert act(nav, s, Action.TURN_LEFT)[0].yaw_rad == pytest.approx(math.radians(30))
    assert act(nav, s, Action.TURN_RIGHT)[0].yaw_rad == pytest.approx(-math.radians(30))
    up = s
    for _ in range(4):
        up = act(nav, up, Action.LOOK_UP)[0]
    assert up.tilt_rad == pytest.approx(math.pi / 2)
    assert act(nav, s, Action.LOOK_DOWN)[0].tilt_rad == pytest.approx(-math.radians(30))


def test_episode_frame_pose() -> None:
    start = AgentState(5.0, 1.0, math.pi / 2)
    pose = episode_pose(start, AgentState(5.0, 1.25, math.pi / 2 + 0.3))
    assert (pose.x_m, pose.y_m, pose.heading_rad) == pytest.approx((0.25, 0.0, 0.3))
    left = episode_pose(start, AgentState(4.0, 1.0, math.pi / 2))
    assert (left.x_m, left.y_m) == pytest.approx((0.0, 1.0))


def test_geodesic_distance_around_an_l_shaped_corridor() -> None:
    # Horizontal leg: rows 0-4, cols 0-34; vertical leg: rows 0-44, cols 30-34 (5 cells = 0.25 m wide).
    navigable = np.zeros((45, 35), bool)
    navigable[0:5, :] = True
    navigable[:, 30:35] = True
    target = np.zeros_like(navigable)
    target[2, 2] = True
    field = geodesic_field(navigable, target, CELL)
    # By hand: the shortest path bends round the inner corner cell (4, 30):
    # |(2,2)-(4,30)| + |(4,30)-(42,32)| = sqrt(2^2+28^2) + sqrt(38^2+2^2) = 66.12 cells = 3.306 m,
    # against 2.5 m straight through the wall.
    assert field[42, 32] == pytest.approx(3.306, rel=0.03)
    assert field[2, 2] == 0.0
    assert np.isinf(field[40, 5])  # not navigable


def test_unreachable_island_is_infinite() -> None:
    navigable = np.zeros((10, 30), bool)
    navigable[:, :10] = True
    navigable[:, 20:] = True
    target = np.zeros_like(navigable)
    target[5, 2] = True
    field = geodesic_field(navigable, target, CELL)
    assert np.isfinite(field[5, 8]) and np.isinf(field[5, 25])


def _box_object(x: float, y: float, size: float = 0.4) -> SceneObject:
    box = OrientedBox((x, y), 0.0, (size, size, 0.8))
    mesh = trimesh.creation.box((size, size, 0.8))
    mesh.apply_translation((x, y, 0.4))
    return SceneObject(1, "chair", box, (Part(mesh, (100, 100, 100)),))


def test_view_points_lie_within_one_metre_of_the_footprint() -> None:
    nav = open_room()
    obj = _box_object(2.0, 2.0)  # footprint x in [1.8, 2.2]
    points = view_points(nav, [obj])
    row = nav.frame.cell_of(2.0, 2.0)[0]
    inside = nav.frame.cell_of(2.2 + 0.97, 2.0)[1]
    outside = nav.frame.cell_of(2.2 + 1.08, 2.0)[1]
    assert points[row, inside] and not points[row, outside]


def _goal_column(nav: NavGrid, x: float) -> np.ndarray:
    targets = np.zeros(nav.frame.shape, bool)
    targets[:, nav.frame.cell_of(x, 2.0)[1]] = True
    return geodesic_field(nav.navigable, targets, CELL)


def test_success_just_inside_and_just_outside_a_tenth_of_a_metre() -> None:
    nav = open_room()
    field = _goal_column(nav, 1.0)  # view points: the cell column whose centre is x = 1.025
    x_goal = nav.frame.xy_of(0, nav.frame.cell_of(1.0, 2.0)[1])[0]
    for offset, expected in ((0.09, True), (0.115, False)):
        agent = AgentState(x_goal + offset, nav.frame.xy_of(40, 0)[1], math.pi)
        state = ep.EpisodeState("e", "s", "chair", 0, agent, agent, 1.0, step=3, done=True, stopped=True)
        m = ep.metrics(state, field, nav)
        assert m.distance_to_goal_m == pytest.approx(offset, abs=1e-9)
        assert m.success is expected
    not_stopped = ep.EpisodeState("e", "s", "chair", 0, agent, AgentState(x_goal, 2.0, 0.0), 1.0, done=True)
    assert ep.metrics(not_stopped, field, nav).success is False


def _run(nav: NavGrid, field: np.ndarray, start: AgentState, actions: list[Action]) -> ep.EpisodeState:
    shortest = distance_at(field, nav.frame, start.x_m, start.y_m)
    state = ep.EpisodeState("e", "s", "chair", 0, start, start, shortest)
    for action in actions:
        state, _ = ep.advance(state, action, nav)
    return state


def test_spl_is_one_on_the_shortest_path_and_less_on_a_detour() -> None:
    nav = open_room()
    field = _goal_column(nav, 1.0)
    row = 40
    x_goal, y = nav.frame.xy_of(row, nav.frame.cell_of(1.0, 2.0)[1])
    start = AgentState(x_goal + 2.0, y, math.pi)  # 2 m east of the goal column, facing west
    straight = _run(nav, field, start, [Action.MOVE_FORWARD] * 8 + [Action.STOP])
    m = ep.metrics(straight, field, nav)
    assert m.success and m.spl == pytest.approx(1.0)
    detour_actions = [Action.TURN_RIGHT] * 3 + [Action.MOVE_FORWARD] * 2 + [Action.TURN_LEFT] * 3
    detour_actions += [Action.MOVE_FORWARD] * 8 + [Action.TURN_LEFT] * 3 + [Action.MOVE_FORWARD] * 2
    detour_actions += [Action.STOP]
    detour = _run(nav, field, start, detour_actions)
    md = ep.metrics(detour, field, nav)
    assert md.success and md.spl == pytest.approx(2.0 / 3.0, abs=0.01)
    assert detour.path_length_m == pytest.approx(3.0)


def test_episode_limit_and_acting_after_the_end() -> None:
    nav = open_room()
    start = AgentState(2.0, 2.0, 0.0)
    state = ep.EpisodeState("e", "s", "chair", 0, start, start, 1.0)
    for _ in range(3):
        state, _ = ep.advance(state, Action.TURN_LEFT, nav, max_steps=3)
    assert state.done and not state.stopped
    with pytest.raises(ObjnavError) as err:
        ep.advance(state, Action.TURN_LEFT, nav)
    assert err.value.code == SimError.EPISODE_DONE


def test_starts_are_deterministic_and_within_range() -> None:
    nav = open_room()
    field = _goal_column(nav, 0.5)
    a = ep.sample_start(nav, field, "procgen:1", "chair", 4, 1.0, 3.0)
    b = ep.sample_start(nav, field, "procgen:1", "chair", 4, 1.0, 3.0)
    c = ep.sample_start(nav, field, "procgen:1", "chair", 5, 1.0, 3.0)
    assert a == b and a != c
    assert 1.0 <= distance_at(field, nav.frame, a.x_m, a.y_m) <= 3.0 + CELL
    with pytest.raises(ObjnavError) as err:
        ep.sample_start(nav, field, "procgen:1", "chair", 0, 30.0, 40.0)
    assert err.value.code == SimError.NO_VALID_START


def test_state_json_round_trip() -> None:
    s = AgentState(1.0, 2.0, 0.5, -0.5)
    state = ep.EpisodeState("e", "procgen:1", "bed", 3, s, s, 4.2, step=2, path_xy=((1.0, 2.0),))
    assert ep.EpisodeState.from_json(state.to_json()) == state


def test_navgrid_from_triangles_blocks_furniture_in_the_agent_band_only() -> None:
    floor = trimesh.creation.box((4.0, 4.0, 0.02))
    floor.apply_translation((2.0, 2.0, -0.01))
    table = _box_object(1.0, 2.0)  # 0..0.8 m high: blocks
    lamp = trimesh.creation.box((0.4, 0.4, 0.2))
    lamp.apply_translation((3.0, 2.0, 1.8))  # above the agent: does not block
    scene = Scene("t", [Part(floor, (1, 1, 1)), Part(lamp, (2, 2, 2))], [table])
    nav = build_navgrid(scene, 0.18, 0.88)
    assert not nav.is_navigable_xy(1.0, 2.0) and not nav.is_navigable_xy(1.35, 2.0)
    assert nav.is_navigable_xy(1.45, 2.0) and nav.is_navigable_xy(3.0, 2.0)


def test_view_points_do_not_reach_through_a_wall() -> None:
    rows = cols = 80
    free = np.zeros((rows, cols), bool)
    free[1:-1, 1:-1] = True
    free[:, 50] = False  # a wall at x = 2.5 m
    nav = from_masks(GridFrame(0.0, rows * CELL, (rows, cols)), np.ones_like(free), ~free, 0.0)
    points = view_points(nav, [_box_object(2.2, 2.0, size=0.3)])  # footprint x in [2.05, 2.35]
    row = nav.frame.cell_of(2.2, 2.0)[0]
    assert points[row, nav.frame.cell_of(1.5, 2.0)[1]]  # 0.55 m in front, same side
    assert not points[row, nav.frame.cell_of(2.7, 2.0)[1]]  # 0.35 m away, behind the wall


def _furniture(
    category: str, x: float, y: float, size_xy: tuple[float, float], height_m: float
) -> SceneObject:
    box = OrientedBox((x, y), 0.0, (size_xy[0], size_xy[1], height_m))
    mesh = trimesh.creation.box((size_xy[0], size_xy[1], height_m))
    mesh.apply_translation((x, y, height_m / 2))
    return SceneObject(2, category, box, (Part(mesh, (100, 100, 100)),))


def _room_with(blocker: SceneObject) -> NavGrid:
    """The open room with ``blocker``'s footprint taken out of the free floor."""
    nav = open_room()
    blocked = footprint_mask(nav.frame, blocker)
    return from_masks(nav.frame, np.ones_like(nav.free), ~(nav.free & ~blocked), 0.0)


def test_a_low_coffee_table_in_front_of_a_couch_hides_nothing() -> None:
    couch = _furniture("couch", 0.5, 2.0, (0.8, 2.0), 0.85)  # against the wall x = 0, front at x = 0.9
    table = _furniture("coffee table", 1.3, 2.0, (0.6, 1.0), 0.45)  # x in [1.0, 1.6]
    nav = _room_with(table)
    row, col = nav.frame.cell_of(1.8, 2.0)  # 0.9 m from the couch's front, just past the table
    assert not view_points(nav, [couch])[row, col]  # measured around the table: farther than 1 m
    see_over = below_sight([couch, table], sensor_height_m=0.88)
    assert table in see_over
    assert view_points(nav, [couch], see_over=see_over)[row, col]  # in sight over the table


def test_tall_furniture_still_hides_the_goal() -> None:
    couch = _furniture("couch", 0.5, 2.0, (0.8, 2.0), 0.85)
    wardrobe = _furniture("wardrobe", 1.3, 2.0, (0.6, 1.0), 2.0)
    nav = _room_with(wardrobe)
    row, col = nav.frame.cell_of(1.8, 2.0)
    see_over = below_sight([couch, wardrobe], sensor_height_m=0.88)
    assert wardrobe not in see_over
    assert not view_points(nav, [couch], see_over=see_over)[row, col]


@pytest.mark.parametrize("scene_id", ["procgen:100000", "procgen:7"])
def test_view_points_marched_in_a_window_are_those_of_the_whole_grid(scene_id: str) -> None:
    from objnav.contracts.common import AGENT_HEIGHT_M, AGENT_RADIUS_M, GOAL_CATEGORIES
    from services.sim.settings import SimSettings
    from services.sim.world import load_scene

    scene = load_scene(scene_id, SimSettings().scene_dir)
    nav = build_navgrid(scene, AGENT_RADIUS_M, AGENT_HEIGHT_M)
    see_over = below_sight(scene.objects, 0.88)
    passable = sight_passable(nav, see_over)
    checked = 0
    for goal in GOAL_CATEGORIES:
        instances = scene.instances_of(goal)
        whole = np.zeros(nav.frame.shape, bool)
        for obj in instances:
            footprint = footprint_mask(nav.frame, obj)
            whole |= geodesic_field(passable | footprint, footprint, nav.frame.cell_size_m) <= 1.0
        whole &= nav.navigable
        assert np.array_equal(view_points(nav, instances, see_over=see_over), whole), goal
        checked += bool(instances)
    assert checked >= 4


def test_view_points_of_an_object_at_the_grids_edge() -> None:
    nav = open_room()
    corner = _box_object(0.1, 0.1, size=0.2)  # its window is cut by the grid's border
    points = view_points(nav, [corner])
    footprint = footprint_mask(nav.frame, corner)
    whole = (geodesic_field(nav.free | footprint, footprint, nav.frame.cell_size_m) <= 1.0) & nav.navigable
    assert points.any() and np.array_equal(points, whole)
