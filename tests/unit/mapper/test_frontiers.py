"""Frontiers of hand-drawn explored areas."""

from __future__ import annotations

import numpy as np

from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig
from services.mapper.core.frontiers import find_frontiers, frontier_edges, path_distance_cells

CONFIG = MapperConfig()


def walled_room(top: int, left: int, bottom: int, right: int) -> LayoutMap:
    """An explored room with walls on its outline (inclusive bounds)."""
    layout = LayoutMap.empty()
    layout.explored[top : bottom + 1, left : right + 1] = True
    layout.obstacle[top, left : right + 1] = True
    layout.obstacle[bottom, left : right + 1] = True
    layout.obstacle[top : bottom + 1, left] = True
    layout.obstacle[top : bottom + 1, right] = True
    return layout


def test_room_with_one_open_doorway_has_one_frontier_at_the_doorway() -> None:
    layout = walled_room(440, 440, 520, 520)
    layout.obstacle[470:491, 520] = False  # a 1 m doorway in the east wall
    frontiers = find_frontiers(layout, (480, 480), CONFIG)
    assert len(frontiers) == 1
    door = frontiers[0]
    assert set(door.cols.tolist()) == {520}
    assert door.rows.min() >= 470 and door.rows.max() <= 490
    assert door.cell == (480, 520)
    assert abs(door.distance_m - 2.0) < 0.1
    assert door.utility == door.size_cells + 8  # closer than 3 m


def test_closed_room_has_no_frontier() -> None:
    layout = walled_room(440, 440, 520, 520)
    assert find_frontiers(layout, (480, 480), CONFIG) == []


def test_holes_in_the_explored_floor_of_a_room_are_no_frontiers() -> None:
    """Unexplored cells inside explored space (under a table, a strip along a wall the camera
    only grazed) are no candidates: only the explored area's outline is, so the one frontier of
    a room with a doorway stays the doorway."""
    layout = walled_room(440, 440, 520, 520)
    layout.explored[470:486, 460:476] = False  # under a table: 0.8 m square never seen
    layout.obstacle[470, 460:476] = True  # the table's edge seen from one side
    layout.explored[441:519, 441:444] = False  # a 3-cell strip along the west wall
    layout.explored[500:505, 490:495] = False  # a small hole in open floor
    assert find_frontiers(layout, (480, 500), CONFIG) == []
    layout.obstacle[470:491, 520] = False  # open a 1 m doorway in the east wall
    frontiers = find_frontiers(layout, (480, 500), CONFIG)
    assert len(frontiers) == 1
    assert set(frontiers[0].cols.tolist()) == {520}


def test_chains_of_four_cells_or_fewer_are_dropped() -> None:
    layout = walled_room(440, 440, 520, 520)
    layout.obstacle[478:485, 520] = False  # 7 open cells; the dilated wall ends leave 5
    assert len(find_frontiers(layout, (480, 480), CONFIG)) == 1
    layout.obstacle[478:485, 520] = True
    layout.obstacle[479:485, 520] = False  # 6 open cells -> 4 left: dropped
    assert find_frontiers(layout, (480, 480), CONFIG) == []


def test_frontiers_too_far_are_dropped_and_the_best_four_kept() -> None:
    layout = walled_room(370, 370, 590, 590)  # 11 m room, agent in the middle
    layout.obstacle[470:491, 590] = False  # doorway 5.5 m east: too far
    assert find_frontiers(layout, (480, 480), CONFIG) == []
    assert len(find_frontiers(layout, (480, 500), CONFIG)) == 1  # 4.5 m: kept
    # an open region 1-4 m away in each direction: five openings, only four are kept
    layout = walled_room(440, 440, 520, 520)
    for rows, cols in [
        (np.s_[450:460], 520),
        (np.s_[465:475], 520),
        (np.s_[485:495], 520),
        (np.s_[450:470], 440),
        (np.s_[490:495], 440),
    ]:
        layout.obstacle[rows, cols] = False
    frontiers = find_frontiers(layout, (480, 480), CONFIG)
    assert len(frontiers) == 4
    utilities = [f.utility for f in frontiers]
    assert utilities == sorted(utilities, reverse=True)
    assert frontiers[0].size_cells == max(f.size_cells for f in frontiers)
    assert [f.rank for f in frontiers] == [0, 1, 2, 3]


def test_frontier_next_to_the_agent_is_dropped() -> None:
    layout = walled_room(470, 470, 490, 490)
    layout.obstacle[475:486, 490] = False  # doorway 0.5 m east of the agent at (480, 481)
    assert find_frontiers(layout, (480, 484), CONFIG) == []  # 0.3 m away: < 0.5 m
    assert len(find_frontiers(layout, (480, 474), CONFIG)) == 1  # 0.8 m away


def test_unexplored_border_is_a_frontier_but_obstacles_are_not() -> None:
    explored = np.zeros((40, 40), bool)
    explored[10:30, 10:30] = True
    obstacle = np.zeros((40, 40), bool)
    obstacle[10:30, 29] = True  # east side is a wall
    edges = frontier_edges(explored, obstacle, CONFIG)
    assert edges[10:30, 10].sum() >= 18  # west outline
    assert not edges[:, 28:].any()  # the wall and the cells next to it


def test_path_distance_goes_around_a_wall() -> None:
    blocked = np.zeros((50, 50), bool)
    blocked[5:45, 25] = True  # wall with gaps at both ends
    dist = path_distance_cells(blocked, (25, 20), max_cells=100)
    assert abs(dist[25, 15] - 5) < 1.0
    assert dist[25, 30] > 30  # must go around: ~2 x 20 + 10
    assert np.isinf(dist[25, 25])
    near = path_distance_cells(blocked, (25, 20), max_cells=8)
    assert np.isinf(near[25, 5]) and np.isfinite(near[25, 15])


def two_rooms_with_a_gap(gap_cells: int, east_col: int = 560) -> LayoutMap:
    """Explored 4 m tall, walled but for its east side at ``east_col`` (the frontier, 4.5 m from
    the agent at (480, 470) by default); a partition at column 500 with one opening of
    ``gap_cells`` rows in the middle."""
    layout = walled_room(440, 440, 520, east_col)
    layout.obstacle[441:520, east_col] = False  # the east side is open: the explored area's edge
    layout.obstacle[440:521, 500] = True
    top = 480 - gap_cells // 2
    layout.obstacle[top : top + gap_cells, 500] = False
    return layout


def test_a_frontier_behind_a_gap_narrower_than_the_agent_is_not_offered() -> None:
    # 5 open cells (0.25 m): the planner's obstacles, grown by the agent's radius (3 cells), close
    # it; grown by one cell, as before, it stayed open and the frontier was offered at 4.5 m.
    assert find_frontiers(two_rooms_with_a_gap(5), (480, 470), CONFIG) == []
    # 0.65 m: 7 cells stay open after growing; the frontier is offered at its straight distance.
    [east] = find_frontiers(two_rooms_with_a_gap(13), (480, 470), CONFIG)
    assert set(east.cols.tolist()) == {560}
    assert abs(east.distance_m - 4.5) < 0.15


def test_the_offered_distance_is_the_path_the_planner_walks() -> None:
    from objnav.contracts.planner import PlanOptions

    options = PlanOptions()
    assert CONFIG.frontier_path_obstacle_radius_cells == options.obstacle_dilation_cells
    assert CONFIG.frontier_path_goal_radius_cells == options.goal_dilation_cells
    # The narrow gap at the middle is closed to the agent, a wide one at the south end is open:
    # the frontier is measured along the detour, not through the gap.
    layout = two_rooms_with_a_gap(5, east_col=540)
    layout.obstacle[500:519, 500] = False
    [east] = find_frontiers(layout, (470, 470), CONFIG)
    straight_m = float(np.hypot(*np.subtract(east.cell, (470, 470)))) * CONFIG.cell_size_m
    assert east.distance_m > straight_m + 0.7  # about 4.5 m by the south opening, 3.5 m straight


def test_an_agent_against_a_wall_still_gets_frontiers() -> None:
    layout = walled_room(440, 440, 520, 520)
    layout.obstacle[470:491, 520] = False  # doorway in the east wall
    # two cells from the west wall: inside the obstacles grown by the agent's radius
    [door] = find_frontiers(layout, (480, 442), CONFIG)
    assert abs(door.distance_m - (520 - 442) * CONFIG.cell_size_m) < 0.15


def test_beyond_range_gives_the_nearest_frontiers_the_range_leaves_out() -> None:
    layout = walled_room(370, 370, 590, 590)  # 11 m room, agent in the middle
    layout.obstacle[470:491, 590] = False  # doorway 5.5 m east
    layout.obstacle[370, 400:421] = False  # doorway 6.8 m north-west
    agent = (480, 480)
    assert find_frontiers(layout, agent, CONFIG) == []
    far = find_frontiers(layout, agent, CONFIG, beyond_range=True)
    assert [f.cell for f in far] == [(480, 590), (370, 410)]  # nearest first
    assert 5.4 < far[0].distance_m < 5.7 and far[0].distance_m < far[1].distance_m
    assert far[0].utility == far[0].size_cells  # no bonus: none is near
    # in range, the thesis's rule answers and beyond_range leaves that frontier out
    near = find_frontiers(layout, (480, 500), CONFIG)
    assert [f.cell for f in near] == [(480, 590)]
    assert [f.cell for f in find_frontiers(layout, (480, 500), CONFIG, beyond_range=True)] == [(370, 410)]


def room_seen_through_a_narrow_door() -> LayoutMap:
    """A room whose east door the map draws 5 cells (0.25 m) wide, and the explored area the agent
    saw through it: shut around obstacles grown by the agent's radius, open around one cell."""
    layout = walled_room(440, 440, 520, 520)
    layout.obstacle[478:483, 520] = False
    layout.explored[478:483, 520:541] = True
    layout.explored[455:506, 541:571] = True
    return layout


def test_a_door_drawn_too_narrow_is_offered_beyond_range_when_nothing_else_is_reachable() -> None:
    layout = room_seen_through_a_narrow_door()
    agent = (480, 480)
    assert find_frontiers(layout, agent, CONFIG) == []  # at the agent's radius, nothing reachable
    far = find_frontiers(layout, agent, CONFIG, beyond_range=True)
    assert far, "the frontiers behind the door, through it"
    assert all(f.cell[1] > 520 for f in far) and far[0].distance_m < 5.0  # nearer than the range
    assert far == sorted(far, key=lambda f: f.distance_m)
    off = MapperConfig(frontier_narrow_radius_cells=CONFIG.frontier_path_obstacle_radius_cells)
    assert find_frontiers(layout, agent, off, beyond_range=True) == []


def test_a_door_shut_by_collisions_is_not_offered() -> None:
    layout = room_seen_through_a_narrow_door()
    layout.collision[478:483, 519] = True  # forward moves failed in the doorway
    assert find_frontiers(layout, (480, 480), CONFIG, beyond_range=True) == []


def test_an_agent_in_a_passage_too_narrow_for_its_radius_gets_the_frontiers_through_it() -> None:
    # A 5-cell corridor in a solid block: around obstacles grown by the agent's radius there is no
    # free cell within 1 m of the agent to start from; around one cell there is, and the way out.
    layout = LayoutMap.empty()
    layout.obstacle[440:521, 430:511] = True
    layout.obstacle[478:483, 440:511] = False
    layout.explored[478:483, 440:511] = True
    layout.explored[460:501, 511:541] = True
    agent = (480, 460)
    assert find_frontiers(layout, agent, CONFIG) == []
    far = find_frontiers(layout, agent, CONFIG, beyond_range=True)
    assert far and all(f.cell[1] > 510 for f in far)
