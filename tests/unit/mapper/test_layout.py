"""Layout map from literal depth images: obstacles where walls are, explored floor, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from objnav.contracts.common import Camera, Pose
from objnav.contracts.mapper import MapperError
from objnav.errors import ObjnavError
from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig
from services.mapper.core.episode import add_observation
from services.mapper.core.layout import collision_cells, integrate_observation
from tests.unit.mapper.scenes import floor_depth, wall_depth

CAMERA = Camera()
CONFIG = MapperConfig()
ORIGIN = (480, 480)


def test_wall_east_at_two_metres_is_obstacle_in_column_520() -> None:
    layout = LayoutMap.empty()
    integrate_observation(layout, wall_depth(CAMERA, 2.0), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    rows, cols = np.nonzero(layout.obstacle)
    assert set(cols.tolist()) == {520}  # x = 2.0 m -> 40 cells east of the origin
    half_width_cells = 2.0 * math.tan(math.radians(CAMERA.hfov_deg / 2)) / 0.05
    assert rows.min() == pytest.approx(480 - half_width_cells, abs=1.5)
    assert rows.max() == pytest.approx(480 + half_width_cells, abs=1.5)


def test_wall_north_of_a_displaced_agent() -> None:
    layout = LayoutMap.empty()
    pose = Pose(x_m=1.0, y_m=-0.5, heading_rad=math.pi / 2)
    integrate_observation(layout, wall_depth(CAMERA, 3.0), pose, CAMERA, CONFIG)
    rows, cols = np.nonzero(layout.obstacle)
    assert set(rows.tolist()) == {480 - 50}  # y = -0.5 + 3.0 = 2.5 m -> row 430
    assert abs(cols.mean() - (480 + 20)) < 1.0  # centred on x = 1.0 m


def test_floor_only_explores_without_obstacles() -> None:
    layout = LayoutMap.empty()
    result = integrate_observation(
        layout, floor_depth(CAMERA), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG
    )
    assert not layout.obstacle.any()
    assert result.new_obstacle_cells == 0
    assert layout.explored[480, 480 + 60]  # floor 3 m ahead
    assert layout.explored[480, 480 + 10]  # 0.5 m ahead: below the field of view, filled by the fan
    assert layout.explored[ORIGIN]
    assert not layout.explored[480, 480 - 10]  # behind the agent
    assert not layout.explored[480, 480 + 110]  # beyond the 5 m vision range


def test_floor_seen_with_the_camera_tilted_down_has_no_obstacles() -> None:
    layout = LayoutMap.empty()
    tilt = -math.radians(30)
    pose = Pose(x_m=0, y_m=0, heading_rad=0, tilt_rad=tilt)
    integrate_observation(layout, floor_depth(CAMERA, tilt), pose, CAMERA, CONFIG)
    assert not layout.obstacle.any()
    assert layout.explored[480, 480 + 20]


def test_floor_between_agent_and_wall_is_explored_and_beyond_is_not() -> None:
    layout = LayoutMap.empty()
    integrate_observation(layout, wall_depth(CAMERA, 2.0), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    assert layout.explored[480, 481:520].all()
    assert not layout.explored[480, 522:].any()


def test_nan_and_inf_are_missing_and_counted() -> None:
    depth = wall_depth(CAMERA, 2.0)
    depth[:10, :] = np.nan
    depth[10:12, :] = np.inf
    depth[12, :5] = -1.0
    layout = LayoutMap.empty()
    result = integrate_observation(layout, depth, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    assert result.invalid_depth_px == 10 * 640 + 2 * 640 + 5
    assert set(np.nonzero(layout.obstacle)[1].tolist()) == {520}


@pytest.mark.parametrize(
    "depth",
    [
        np.ones((480, 640), np.float64),
        np.ones((240, 320), np.float32),
        np.ones((480, 640, 1), np.float32),
    ],
    ids=["float64", "wrong-shape", "3-d"],
)
def test_bad_depth_is_typed_and_leaves_the_map_unchanged(depth: np.ndarray) -> None:
    layout = LayoutMap.empty()
    add_observation(
        layout, "ep", "f0", wall_depth(CAMERA, 2.0), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG
    )
    before = (layout.obstacle.copy(), layout.explored.copy(), dict(layout.meta))
    with pytest.raises(ObjnavError) as info:
        add_observation(layout, "ep", "f1", depth, Pose(x_m=0, y_m=0, heading_rad=1.0), CAMERA, CONFIG)
    assert info.value.code == MapperError.BAD_DEPTH
    assert (layout.obstacle == before[0]).all() and (layout.explored == before[1]).all()
    assert layout.meta == before[2]


def test_pose_jump_is_rejected_unless_teleport() -> None:
    layout = LayoutMap.empty()
    floor = floor_depth(CAMERA)
    add_observation(layout, "ep", "f0", floor, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    far = Pose(x_m=3.0, y_m=0, heading_rad=0)
    with pytest.raises(ObjnavError) as info:
        add_observation(layout, "ep", "f1", floor, far, CAMERA, CONFIG)
    assert info.value.code == MapperError.POSE_JUMP
    assert layout.meta["observations"] == 1
    _, record = add_observation(layout, "ep", "f1", floor, far, CAMERA, CONFIG, teleport=True)
    assert record.index == 1


def test_pose_off_the_map_is_rejected() -> None:
    layout = LayoutMap.empty()
    with pytest.raises(ObjnavError) as info:
        add_observation(
            layout, "ep", "f0", floor_depth(CAMERA), Pose(x_m=30, y_m=0, heading_rad=0), CAMERA, CONFIG
        )
    assert info.value.code == MapperError.POSE_OFF_MAP


def test_collision_marks_the_strip_in_front_of_the_body() -> None:
    layout = LayoutMap.empty()
    pose = Pose(x_m=0, y_m=0, heading_rad=0)
    result = integrate_observation(layout, floor_depth(CAMERA), pose, CAMERA, CONFIG, collided=True)
    rows, cols = np.nonzero(layout.collision)
    assert result.collision_cells == len(rows) > 0
    assert cols.min() >= 480 + 3 and cols.max() <= 480 + 6  # 0.18 m .. 0.28 m ahead
    assert rows.min() >= 478 and rows.max() <= 482
    # facing north the strip is above the agent (smaller rows)
    rows_n, cols_n = collision_cells(Pose(x_m=0, y_m=0, heading_rad=math.pi / 2), CONFIG)
    assert rows_n.max() <= 480 - 3 and abs(cols_n.mean() - 480) < 1


def test_without_collision_the_layer_stays_empty() -> None:
    layout = LayoutMap.empty()
    integrate_observation(layout, floor_depth(CAMERA), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    assert not layout.collision.any()


def test_columns_without_readings_add_no_explored_area() -> None:
    depth = wall_depth(CAMERA, 2.0)
    depth[:, 240:400] = 0.0  # about +-12 degrees straight ahead: no reading at all
    layout = LayoutMap.empty()
    integrate_observation(layout, depth, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    assert not layout.explored[480, 500]  # 1 m straight ahead: nothing seen there
    assert not layout.obstacle[478:483, 520].any()
    assert layout.explored[480 - 10, 500]  # 1 m ahead, 0.5 m left: inside the fan of seen columns
    assert layout.obstacle[480 - 20, 520]
