"""Exploration coverage: the share of a scene's reachable floor that the agent's map has explored.

The agent's map lives in the episode frame (origin at the start, x along the start heading,
:class:`~objnav.geometry.MapGeometry` cells); the scene's floor in the scene frame (a
``GridFrame`` of its own). Both are 5 cm grids; each reachable floor cell is carried into the
episode frame and looked up in the explored channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid


@dataclass(frozen=True)
class FloorGrid:
    """A scene-frame grid: cell (0, 0)'s top-left corner is (x_min_m, y_max_m)."""

    x_min_m: float
    y_max_m: float
    cell_size_m: float
    reachable: BoolGrid  # (H, W) floor cells the agent can reach from its start


def reachable_from(navigable: BoolGrid, start_cell: tuple[int, int]) -> BoolGrid:
    """The 8-connected component of ``navigable`` holding ``start_cell`` (empty if it holds none)."""
    labels, _ = ndimage.label(navigable, structure=np.ones((3, 3)))
    row, col = start_cell
    inside = 0 <= row < labels.shape[0] and 0 <= col < labels.shape[1]
    label = labels[row, col] if inside else 0
    if label == 0:
        return np.zeros(navigable.shape, bool)
    return np.asarray(labels == label)


def floor_in_episode_cells(
    floor: FloorGrid, start_xy_m: tuple[float, float], start_yaw_rad: float, geometry: MapGeometry
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(rows, cols) in the episode map of every reachable floor cell's centre (may fall off the map)."""
    rows, cols = np.nonzero(floor.reachable)
    x = floor.x_min_m + (cols + 0.5) * floor.cell_size_m - start_xy_m[0]
    y = floor.y_max_m - (rows + 0.5) * floor.cell_size_m - start_xy_m[1]
    c, s = math.cos(start_yaw_rad), math.sin(start_yaw_rad)
    return geometry.cells_of(c * x + s * y, -s * x + c * y)


def explored_fraction(
    explored: BoolGrid, episode_rows: npt.NDArray[np.int64], episode_cols: npt.NDArray[np.int64]
) -> float:
    """Share of the floor cells (given in episode-map cells) that ``explored`` (S, S) marks."""
    if len(episode_rows) == 0:
        return 0.0
    size = explored.shape[0]
    inside = (episode_rows >= 0) & (episode_rows < size) & (episode_cols >= 0) & (episode_cols < size)
    hit = np.zeros(len(episode_rows), bool)
    hit[inside] = explored[episode_rows[inside], episode_cols[inside]]
    return float(hit.mean())
