"""An object goal is planned to on its outline: the agent goes to the object's side it can reach.

Before, the goal was the instance's one cell nearest to the agent in a straight line. When that
side of the object is against a wall, the planner could only go to the wall's near side, and as
the agent moved the goal moved with it.
"""

from __future__ import annotations

import math

import numpy as np

from objnav.contracts.common import Action, Pose
from objnav.geometry import MapGeometry
from services.mapper.core.objects import ObjectCells, instances, outline_cells
from services.planner.core.planner import Planner
from tests.unit.planner.test_core import run_episode

SIZE = 120
GEO = MapGeometry(SIZE, 0.05)
COUCH_ROWS, COUCH_COLS = range(40, 80), range(64, 82)  # 2.0 m x 0.9 m
WALL_COLS, WALL_ROWS = range(50, 64), range(20, 100)  # 0.7 m thick, against the couch's west face


def test_the_outline_is_the_group_s_edge() -> None:
    block = np.array([(r, c) for r in range(10, 13) for c in range(20, 24)])  # 3 x 4
    edge = outline_cells(block[:, 0], block[:, 1])
    assert edge == [
        (r, c) for r in range(10, 13) for c in range(20, 24) if (r, c) not in {(11, 21), (11, 22)}
    ]
    assert outline_cells(np.array([5]), np.array([7])) == [(5, 7)]


def couch_world() -> tuple[np.ndarray, ObjectCells]:
    obstacle = np.zeros((SIZE, SIZE), bool)
    for r in WALL_ROWS:
        obstacle[r, WALL_COLS.start : WALL_COLS.stop] = True
    couch = ObjectCells()
    for r in COUCH_ROWS:
        obstacle[r, COUCH_COLS.start : COUCH_COLS.stop] = True
        couch.add(np.array([r * SIZE + c for c in COUCH_COLS], np.int64), 1.0, 0)
    return obstacle, couch


def walk(goal: np.ndarray, obstacle: np.ndarray, pose: Pose) -> Pose:
    actions, _, final, _ = run_episode(Planner(), obstacle, obstacle, pose, goal, max_steps=300)
    assert actions[-1] in (Action.STOP, None), "no stop in 300 steps"
    return final


def distance_to_couch_m(pose: Pose) -> float:
    row, col = GEO.cell_of(pose.x_m, pose.y_m)
    return min(math.hypot(row - r, col - c) for r in COUCH_ROWS for c in COUCH_COLS) * GEO.cell_size_m


def test_a_couch_against_a_wall_is_reached_from_its_open_side() -> None:
    obstacle, couch = couch_world()
    x_m, y_m = GEO.xy_of(60, 30)  # west of the wall, facing east
    start = Pose(x_m=x_m, y_m=y_m, heading_rad=0.0)
    (found,) = instances("couch", couch, (x_m, y_m), GEO, outline=True)
    assert found.nearest_cell[1] == COUCH_COLS.start  # straight ahead, through the wall
    assert found.outline is not None and len(found.outline) == 2 * 40 + 2 * 16

    by_outline = walk(np.array(found.outline), obstacle, start)
    assert distance_to_couch_m(by_outline) <= 1.0  # round the wall's end, beside the couch

    by_nearest_cell = walk(np.array([found.nearest_cell]), obstacle, start)
    assert GEO.cell_of(by_nearest_cell.x_m, by_nearest_cell.y_m)[1] < WALL_COLS.start  # stuck behind the wall
    assert distance_to_couch_m(by_nearest_cell) > 0.7
