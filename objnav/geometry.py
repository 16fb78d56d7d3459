"""The episode map grid and conversions between metres and cells (pure numpy).

The map is ``size_cells x size_cells`` at ``cell_size_m`` per cell (thesis: 960 x
960 at 5 cm = 48 m), the episode origin (the start) at the centre cell. Grids are
indexed (row, col): col grows with +x, row grows with -y, so an image of the map
shows +x to the right and +y up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

MAP_SIZE_CELLS = 960
CELL_SIZE_M = 0.05


@dataclass(frozen=True)
class MapGeometry:
    size_cells: int = MAP_SIZE_CELLS
    cell_size_m: float = CELL_SIZE_M

    @property
    def origin_cell(self) -> tuple[int, int]:
        return self.size_cells // 2, self.size_cells // 2

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of an episode-frame point (may lie outside the grid)."""
        row0, col0 = self.origin_cell
        return row0 - math.floor(y_m / self.cell_size_m + 0.5), col0 + math.floor(
            x_m / self.cell_size_m + 0.5
        )

    def cells_of(
        self, x_m: npt.NDArray[np.floating], y_m: npt.NDArray[np.floating]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        row0, col0 = self.origin_cell
        rows = row0 - np.floor(y_m / self.cell_size_m + 0.5).astype(np.int64)
        cols = col0 + np.floor(x_m / self.cell_size_m + 0.5).astype(np.int64)
        return rows, cols

    def xy_of(self, row: float, col: float) -> tuple[float, float]:
        """Episode-frame centre (x_m, y_m) of a cell."""
        row0, col0 = self.origin_cell
        return (col - col0) * self.cell_size_m, (row0 - row) * self.cell_size_m

    def contains(self, row: int, col: int) -> bool:
        return 0 <= row < self.size_cells and 0 <= col < self.size_cells

    def contains_cells(
        self, rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]
    ) -> npt.NDArray[np.bool_]:
        """Element-wise :meth:`contains` of cell arrays."""
        return (rows >= 0) & (rows < self.size_cells) & (cols >= 0) & (cols < self.size_cells)


def grid_heading_rad(d_row: float, d_col: float) -> float:
    """Episode-frame heading of a step of (d_row, d_col) cells."""
    return math.atan2(-d_row, d_col)


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
