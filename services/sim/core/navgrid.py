"""The navigable grid: where the agent's centre may stand, from the scene's triangles.

A cell is *free* when a floor triangle covers it and no triangle lies between
``step_height_m`` and the agent's height above it; it is *navigable* when every cell
within the agent's radius is free. Grids are (row, col): row 0 at the largest y,
col 0 at the smallest x (an image of the grid shows +x right, +y up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy import ndimage

from objnav.grids import BoolGrid
from services.sim.core.scene import Scene

CELL_SIZE_M = 0.05
STEP_HEIGHT_M = 0.10
FLOOR_TOLERANCE_M = 0.05
MARGIN_M = 0.5


@dataclass(frozen=True)
class GridFrame:
    """Cell (0, 0)'s top-left corner is (x_min_m, y_max_m)."""

    x_min_m: float
    y_max_m: float
    shape: tuple[int, int]
    cell_size_m: float = CELL_SIZE_M

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        return (
            math.floor((self.y_max_m - y_m) / self.cell_size_m),
            math.floor((x_m - self.x_min_m) / self.cell_size_m),
        )

    def xy_of(self, row: float, col: float) -> tuple[float, float]:
        """World (x, y) of a cell's centre."""
        return (self.x_min_m + (col + 0.5) * self.cell_size_m, self.y_max_m - (row + 0.5) * self.cell_size_m)

    def contains(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def pixels_of(self, xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(N, 2) world points -> (N, 2) continuous (col, row) pixel coordinates (for cv2)."""
        return np.stack(
            [(xy[:, 0] - self.x_min_m) / self.cell_size_m, (self.y_max_m - xy[:, 1]) / self.cell_size_m],
            axis=1,
        )


@dataclass(frozen=True)
class NavGrid:
    frame: GridFrame
    floor: BoolGrid
    free: BoolGrid
    navigable: BoolGrid
    agent_radius_m: float

    def is_navigable_xy(self, x_m: float, y_m: float) -> bool:
        row, col = self.frame.cell_of(x_m, y_m)
        return self.frame.contains(row, col) and bool(self.navigable[row, col])

    def segment_clear(self, start_xy: tuple[float, float], end_xy: tuple[float, float]) -> bool:
        """Whether the agent can move straight from start to end (samples every half cell)."""
        length = math.dist(start_xy, end_xy)
        count = max(2, math.ceil(length / (self.frame.cell_size_m / 2)) + 1)
        for t in np.linspace(0.0, 1.0, count):
            x = start_xy[0] + t * (end_xy[0] - start_xy[0])
            y = start_xy[1] + t * (end_xy[1] - start_xy[1])
            if not self.is_navigable_xy(x, y):
                return False
        return True

    def navigable_area_m2(self) -> float:
        return float(self.navigable.sum()) * self.frame.cell_size_m**2


def erode_by_radius(free: BoolGrid, radius_m: float, cell_size_m: float) -> BoolGrid:
    """Cells whose centre is farther than ``radius_m`` from every non-free cell's centre."""
    dist_cells = ndimage.distance_transform_edt(free)
    return np.asarray(dist_cells * cell_size_m > radius_m, dtype=bool)


def from_masks(frame: GridFrame, floor: BoolGrid, obstacle: BoolGrid, agent_radius_m: float) -> NavGrid:
    free = floor & ~obstacle
    return NavGrid(
        frame, floor, free, erode_by_radius(free, agent_radius_m, frame.cell_size_m), agent_radius_m
    )


def _fill_triangles(shape: tuple[int, int], tris_px: npt.NDArray[np.float64]) -> BoolGrid:
    """Rasterise (N, 3, 2) pixel-space triangles, degenerate (vertical) ones as lines."""
    canvas = np.zeros(shape, np.uint8)
    if len(tris_px):
        shift = 4
        pts = np.round((tris_px - 0.5) * (1 << shift)).astype(np.int32)
        cv2.fillPoly(canvas, list(pts), 1, lineType=cv2.LINE_8, shift=shift)
        cv2.polylines(canvas, list(pts), True, 1, lineType=cv2.LINE_8, shift=shift)
    return canvas.astype(bool)


def build_navgrid(
    scene: Scene, agent_radius_m: float, agent_height_m: float, cell_size_m: float = CELL_SIZE_M
) -> NavGrid:
    """Rasterise every triangle of the scene: floors up, obstacles in the agent's height band."""
    x0, y0, x1, y1 = scene.bounds_xy()
    shape = (
        math.ceil((y1 - y0 + 2 * MARGIN_M) / cell_size_m),
        math.ceil((x1 - x0 + 2 * MARGIN_M) / cell_size_m),
    )
    frame = GridFrame(x0 - MARGIN_M, y1 + MARGIN_M, shape, cell_size_m)
    meshes = [p.mesh for p in scene.structure] + [p.mesh for o in scene.objects for p in o.parts]
    tris = np.concatenate([m.triangles for m in meshes])
    normals_z = np.concatenate([m.face_normals[:, 2] for m in meshes])
    z_lo, z_hi = tris[:, :, 2].min(axis=1), tris[:, :, 2].max(axis=1)
    floor_z = scene.floor_z_m
    is_floor = (normals_z > 0.9) & (np.abs(z_hi - floor_z) < FLOOR_TOLERANCE_M)
    in_band = (z_hi > floor_z + STEP_HEIGHT_M) & (z_lo < floor_z + agent_height_m)
    px = frame.pixels_of(tris[:, :, :2].reshape(-1, 2)).reshape(-1, 3, 2)
    floor = _fill_triangles(shape, px[is_floor])
    obstacle = _fill_triangles(shape, px[in_band])
    return from_masks(frame, floor, obstacle, agent_radius_m)
