"""One floor of a Gibson house as objnav stores it, and its frames.

Frames. SemExp's map cell (row, col) of a Habitat position (x, y, z) (y up) is
``row = int((x - min_y) * 20)``, ``col = int((z - min_x) * 20)`` with
``min_x, min_y = origin_cm / 100`` (L3MVN ``envs/habitat/objectgoal_env.py``). objnav's
scene frame is z-up and right-handed: ``x_scene = z_habitat``, ``y_scene = x_habitat``,
``z_scene = y_habitat - floor_height`` (a proper rotation, so turning left stays
counter-clockwise). The navigation grid (row 0 at the largest y) is therefore the map
flipped upside down: ``grid_row = H - 1 - map_row``, ``grid_col = map_col``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from objnav.contracts.gibson import OBJNAV_CATEGORY, SEMEXP_CATEGORIES, SEMEXP_CELL_SIZE_M
from objnav.geometry import wrap_angle_rad
from objnav.grids import BoolGrid
from services.sim.core.navgrid import GridFrame


@dataclass(frozen=True)
class HouseMap:
    """``navigable_map``: (H, W) bool; ``objects_map``: (15, H, W) bool, SemExp channel order.
    Both in SemExp's map orientation (row = Habitat x, col = Habitat z)."""

    house: str
    floor: int
    floor_height_m: float
    origin_cm: tuple[int, int]
    navigable_map: BoolGrid
    objects_map: BoolGrid
    cell_size_m: float = SEMEXP_CELL_SIZE_M

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.navigable_map.shape[0]), int(self.navigable_map.shape[1]))

    @property
    def min_x_m(self) -> float:
        """SemExp's ``min_x`` (pairs with Habitat z, the map's columns)."""
        return self.origin_cm[0] / 100.0

    @property
    def min_y_m(self) -> float:
        """SemExp's ``min_y`` (pairs with Habitat x, the map's rows)."""
        return self.origin_cm[1] / 100.0

    def grid_frame(self) -> GridFrame:
        h, w = self.shape
        return GridFrame(self.min_x_m, self.min_y_m + h * self.cell_size_m, (h, w), self.cell_size_m)

    def to_grid(self, grid: BoolGrid) -> BoolGrid:
        """A map-oriented (..., H, W) array in navigation-grid orientation."""
        return np.ascontiguousarray(grid[..., ::-1, :])

    def category_grid(self, category: str) -> BoolGrid:
        """The footprint of a category (SemExp or objnav spelling), grid orientation."""
        names = [OBJNAV_CATEGORY.get(c, c) for c in SEMEXP_CATEGORIES]
        if category in SEMEXP_CATEGORIES:
            index = SEMEXP_CATEGORIES.index(category)
        elif category in names:
            index = names.index(category)
        else:
            return np.zeros(self.shape, bool)
        return self.to_grid(self.objects_map[index])

    # -- Habitat <-> scene <-> map --------------------------------------------
    def scene_xy_of_habitat(self, position: tuple[float, float, float]) -> tuple[float, float]:
        x_h, _, z_h = position
        return float(z_h), float(x_h)

    def habitat_of_scene_xy(self, x_m: float, y_m: float) -> tuple[float, float, float]:
        return float(y_m), self.floor_height_m, float(x_m)

    def map_cell_of_habitat(self, position: tuple[float, float, float]) -> tuple[int, int]:
        """SemExp's own formula (truncation, as ``int()`` does)."""
        x_h, _, z_h = position
        return int((x_h - self.min_y_m) * 20.0), int((z_h - self.min_x_m) * 20.0)

    def grid_cell_of_map_cell(self, row: int, col: int) -> tuple[int, int]:
        return self.shape[0] - 1 - row, col


def yaw_of_habitat_quaternion(wxyz: tuple[float, float, float, float]) -> float:
    """Scene yaw (rad, counter-clockwise from +x) of a Habitat agent rotation about +y.

    Habitat's agent looks along its local -z: after a rotation by theta about +y it looks
    along (x, z) = (-sin theta, -cos theta), i.e. scene (x, y) = (-cos theta, -sin theta)."""
    w, _, y, _ = wxyz
    theta = 2.0 * math.atan2(y, w)
    return wrap_angle_rad(theta + math.pi)


def habitat_quaternion_of_yaw(yaw_rad: float) -> tuple[float, float, float, float]:
    """The inverse of :func:`yaw_of_habitat_quaternion`, (w, x, y, z) with w >= 0."""
    theta = wrap_angle_rad(yaw_rad - math.pi)
    w, y = math.cos(theta / 2), math.sin(theta / 2)
    if w < 0:
        w, y = -w, -y
    return (w, 0.0, y, 0.0)
