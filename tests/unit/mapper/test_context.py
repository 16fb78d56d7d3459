"""Field-of-view triangles masked by obstacles, and the >50% frame association rule."""

from __future__ import annotations

import math

import numpy as np

from objnav.geometry import MapGeometry
from services.mapper.core.config import MapperConfig
from services.mapper.core.context import (
    View,
    associate,
    cast_rays,
    coverage,
    fov_mask,
    ray_bearings_rad,
    sample_evenly,
)
from services.mapper.core.frontiers import FrontierChain

CONFIG = MapperConfig()
GEO = MapGeometry()
HFOV = math.radians(79.0)


def east_view(obstacle: np.ndarray) -> View:
    return View(0.0, 0.0, 0.0, HFOV, cast_rays(obstacle, GEO, 0.0, 0.0, 0.0, HFOV, CONFIG))


def covered(mask: np.ndarray, top: int, left: int, row: int, col: int) -> bool:
    return bool(mask[row - top, col - left])


def test_east_facing_triangle_covers_cells_east_but_not_behind_an_obstacle() -> None:
    obstacle = np.zeros((960, 960), bool)
    obstacle[474:487, 520] = True  # a 0.6 m wide box face 2 m east of the agent
    mask, top, left = fov_mask(east_view(obstacle), 4.0, GEO)
    assert covered(mask, top, left, 480, 500)  # 1 m east, in front of the box
    assert covered(mask, top, left, 480, 520)  # the box's own face
    assert not covered(mask, top, left, 480, 540)  # 3 m east, hidden by the box
    assert covered(mask, top, left, 460, 540)  # 3 m east, 1 m north: seen past the box
    assert not covered(mask, top, left, 480, 460)  # behind the agent
    assert not covered(mask, top, left, 480 - 60, 500)  # 3 m north at 1 m east: outside the 79 deg
    assert not covered(mask, top, left, 480, 480 + 81)  # beyond the 4 m range
    assert covered(mask, top, left, 480, 480)  # the vertex


def test_rays_stop_at_the_first_obstacle() -> None:
    obstacle = np.zeros((960, 960), bool)
    obstacle[:, 520] = True  # a wall 2 m east
    rays = cast_rays(obstacle, GEO, 0.0, 0.0, 0.0, HFOV, CONFIG)
    bearings = ray_bearings_rad(HFOV, CONFIG.fov_rays)
    expected = (2.0 - 0.025) / np.cos(bearings)  # the wall cell's near edge
    assert np.allclose(rays, expected, atol=0.06)
    open_rays = cast_rays(np.zeros((960, 960), bool), GEO, 0.0, 0.0, 0.0, HFOV, CONFIG)
    assert np.allclose(open_rays, CONFIG.fov_max_range_m)


def frontier_line() -> FrontierChain:
    """A 20-cell frontier 3 m east of the origin, rows 470..489 (y = +0.5 .. -0.45 m)."""
    rows = np.arange(470, 490, dtype=np.int64)
    cols = np.full(20, 540, dtype=np.int64)
    return FrontierChain(0, (480, 540), (479.5, 540.0), rows, cols, 3.0, 20.0)


def view_blocked_right_of(bearing_deg: float) -> View:
    """Facing east; everything clockwise of ``bearing_deg`` is blocked 1 m away."""
    bearings = np.degrees(ray_bearings_rad(HFOV, CONFIG.fov_rays))
    rays = np.where(bearings < bearing_deg, 1.0, CONFIG.fov_max_range_m).astype(np.float32)
    return View(0.0, 0.0, 0.0, HFOV, rays)


def test_a_frame_attaches_when_it_covers_more_than_half_of_the_frontier() -> None:
    frontier = frontier_line()
    full = view_blocked_right_of(-90.0)  # nothing blocked: 20 of 20 cells
    most = view_blocked_right_of(-3.0)  # y < -0.16 m hidden: rows 470..483 seen, 14 of 20
    few = view_blocked_right_of(3.0)  # y < +0.16 m hidden: rows 470..476 seen, 7 of 20
    west = View(0.0, 0.0, math.pi, HFOV, np.full(CONFIG.fov_rays, 12.0, np.float32))
    fractions = coverage([full, most, few, west], frontier.rows, frontier.cols, np.full(4, 4.0), GEO).mean(
        axis=1
    )
    assert fractions[0] == 1.0 and 0.6 <= fractions[1] <= 0.8 and 0.3 <= fractions[2] <= 0.45
    attached = associate([frontier], [full, most, few, west], CONFIG)
    assert attached == [[0, 1]]


def test_only_cells_in_the_window_around_the_centroid_count() -> None:
    # 20 cells 3 m east plus two 40-cell tails on row 480, one far east (x >= 6 m) and one behind
    # the agent; the centroid stays on the near part and both tails lie outside its 80-cell window.
    rows = np.r_[np.arange(470, 490), np.full(80, 480)].astype(np.int64)
    cols = np.r_[np.full(20, 540), np.arange(600, 640), np.arange(441, 481)].astype(np.int64)
    centroid = (float(rows.mean()), float(cols.mean()))
    frontier = FrontierChain(0, (480, 540), centroid, rows, cols, 3.0, 100.0)
    short_sighted = View(0.0, 0.0, 0.0, HFOV, np.full(CONFIG.fov_rays, 3.5, np.float32))
    seen = coverage([short_sighted], rows, cols, np.array([12.0]), GEO)[0]
    assert seen.mean() < 0.5  # over all its cells the frame covers a minority...
    assert seen[:20].all()  # ...but all of those near the centroid
    assert associate([frontier], [short_sighted], CONFIG) == [[0]]


def test_at_most_eight_frames_sampled_evenly_in_time() -> None:
    views = [view_blocked_right_of(-90.0) for _ in range(20)]
    (attached,) = associate([frontier_line()], views, CONFIG)
    assert attached == [0, 3, 5, 8, 11, 14, 16, 19]
    assert sample_evenly([4, 9], 8) == [4, 9]


def test_rays_do_not_slip_through_the_diagonal_steps_of_a_wall() -> None:
    obstacle = np.zeros((960, 960), bool)
    for k in range(-60, 61):  # an 8-connected diagonal wall along x + y = 2 m
        obstacle[480 + k, 520 + k] = True
    rays = cast_rays(obstacle, GEO, 0.0, 0.0, 0.0, HFOV, CONFIG)
    bearings = ray_bearings_rad(HFOV, CONFIG.fov_rays)
    hit_m = 2.0 / (np.cos(bearings) + np.sin(bearings))
    near = hit_m < 4.0  # within the wall's extent
    assert near.sum() > 100
    assert (rays[near] <= hit_m[near] + 0.1).all()  # without gap closing some reach 12 m


def test_gap_closing_keeps_wall_ends_where_they_are() -> None:
    from services.mapper.core.context import close_diagonal_gaps

    wall = np.zeros((7, 7), bool)
    wall[3, 0:4] = True  # a straight wall ending at column 3
    assert (close_diagonal_gaps(wall) == wall).all()
    step = np.zeros((3, 3), bool)
    step[0, 0] = step[1, 1] = True
    closed = close_diagonal_gaps(step)
    assert closed[0, 1] and closed[1, 0] and not closed[2, 2]
