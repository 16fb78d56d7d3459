"""Integrate one observation into the layout map (obstacle, explored, collision channels)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Camera, Pose
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig
from services.mapper.core.errors import off_map, pose_jump
from services.mapper.core.projection import PointsEpisode, clean_depth, depth_to_points

Cells = tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]


@dataclass(frozen=True)
class Integration:
    """What integrating one observation changed."""

    agent_cell: tuple[int, int]
    mapped_points: int
    new_obstacle_cells: int
    new_explored_cells: int
    invalid_depth_px: int
    collision_cells: int


def check_pose(pose: Pose, previous: Pose | None, teleport: bool, config: MapperConfig) -> tuple[int, int]:
    """The agent's cell; typed errors for a pose off the map or too far from the previous one."""
    geo = config.geometry
    cell = geo.cell_of(pose.x_m, pose.y_m)
    if not geo.contains(*cell):
        raise off_map(
            f"pose ({pose.x_m:.2f}, {pose.y_m:.2f}) m is outside the "
            f"{geo.size_cells * geo.cell_size_m:.0f} m map",
            cell=list(cell),
        )
    if previous is not None and not teleport:
        jump_m = math.hypot(pose.x_m - previous.x_m, pose.y_m - previous.y_m)
        if jump_m > config.max_step_m:
            raise pose_jump(
                f"pose moved {jump_m:.2f} m since the previous observation (at most "
                f"{config.max_step_m:.2f} m per step; set teleport=true if intended)",
                jump_m=round(jump_m, 3),
                max_step_m=config.max_step_m,
            )
    return cell


def _in_grid(geo: MapGeometry, rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]) -> Cells:
    inside = geo.contains_cells(rows, cols)
    return rows[inside], cols[inside]


def visible_fan(
    points: PointsEpisode, pose: Pose, geo: MapGeometry, radius_cells: int
) -> tuple[npt.NDArray[np.bool_], int, int]:
    """Cells between the agent and the farthest mapped point of each image column.

    Returns a mask of shape ``(2r+1, 2r+1)`` centred on the agent's cell with
    its top-left ``(row, col)``. The floor close to the agent is below the
    camera's field of view, so without this fan it would never count as explored.
    Columns without a valid reading collapse onto the agent (nothing is assumed).
    """
    agent_row, agent_col = geo.cell_of(pose.x_m, pose.y_m)
    top, left = agent_row - radius_cells, agent_col - radius_cells
    size = 2 * radius_cells + 1
    apex = (agent_col - left, agent_row - top)
    ends: dict[int, tuple[int, int]] = {}
    if len(points.column):
        order = np.lexsort((points.range_m, points.column))
        sorted_columns = points.column[order]
        last = np.flatnonzero(np.r_[sorted_columns[1:] != sorted_columns[:-1], True])
        farthest = order[last]  # the farthest point of each column with readings
        rows, cols = geo.cells_of(points.x_m[farthest], points.y_m[farthest])
        for column, row, col in zip(sorted_columns[last].tolist(), rows.tolist(), cols.tolist(), strict=True):
            ends[column] = (col - left, row - top)
    vertices = [apex] + [ends.get(column, apex) for column in range(points.columns)]
    mask = np.zeros((size, size), np.uint8)
    cv2.fillPoly(mask, [np.asarray(vertices, np.int32)], 1)
    return mask.astype(bool), top, left


def _or_patch(grid: npt.NDArray[np.bool_], patch: npt.NDArray[np.bool_], top: int, left: int) -> int:
    """OR ``patch`` into ``grid`` at (top, left), clipped to the grid; returns newly set cells."""
    r0, c0 = max(top, 0), max(left, 0)
    r1 = min(top + patch.shape[0], grid.shape[0])
    c1 = min(left + patch.shape[1], grid.shape[1])
    if r0 >= r1 or c0 >= c1:
        return 0
    src = patch[r0 - top : r1 - top, c0 - left : c1 - left]
    dst = grid[r0:r1, c0:c1]
    new = int(np.count_nonzero(src & ~dst))
    dst |= src
    return new


def collision_cells(pose: Pose, config: MapperConfig) -> Cells:
    """Cells of the strip just in front of the agent's body, where a forward move was blocked."""
    geo = config.geometry
    step = geo.cell_size_m / 2.0
    along = np.arange(config.agent_radius_m, config.agent_radius_m + config.collision_length_m + 1e-9, step)
    across = np.arange(-config.collision_width_m / 2.0, config.collision_width_m / 2.0 + 1e-9, step)
    a, c = np.meshgrid(along, across, indexing="ij")
    cos_h, sin_h = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    x = pose.x_m + a * cos_h - c * sin_h
    y = pose.y_m + a * sin_h + c * cos_h
    rows, cols = geo.cells_of(x.ravel(), y.ravel())
    return _in_grid(geo, rows, cols)


def integrate_observation(
    layout: LayoutMap,
    depth_m: npt.NDArray[np.generic],
    pose: Pose,
    camera: Camera,
    config: MapperConfig,
    *,
    collided: bool = False,
) -> Integration:
    """Add one observation to ``layout`` in place. Validates before it changes anything.

    Parameters
    ----------
    layout : the episode's map (channels of shape (S, S), bool)
    depth_m : ndarray of shape (H, W), float32, metres, planar; 0 = no reading.
        NaN, inf and negative values are treated as 0 and counted.
    pose : the agent's pose when the frame was taken (episode frame)
    camera : intrinsics and sensor height of the frame
    collided : the forward move that led to this pose was blocked
    """
    geo = config.geometry
    clean = clean_depth(np.asarray(depth_m), camera)
    agent_cell = geo.cell_of(pose.x_m, pose.y_m)
    points = depth_to_points(clean.depth_m, pose, camera, config.mapping_width_px, config.vision_range_m)
    all_rows, all_cols = geo.cells_of(points.x_m, points.y_m)
    inside = geo.contains_cells(all_rows, all_cols)
    rows, cols, z_m = all_rows[inside], all_cols[inside], points.z_m[inside]
    top_m = camera.sensor_height_m + config.obstacle_above_camera_m
    is_obstacle = (z_m >= config.obstacle_min_height_m) & (z_m <= top_m)

    new_obstacle = _set_cells(layout.obstacle, rows[is_obstacle], cols[is_obstacle])
    new_explored = _set_cells(layout.explored, rows, cols)
    fan, top, left = visible_fan(points, pose, geo, config.vision_range_cells + 1)
    new_explored += _or_patch(layout.explored, fan, top, left)
    marked = 0
    if collided:
        c_rows, c_cols = collision_cells(pose, config)
        _set_cells(layout.collision, c_rows, c_cols)
        marked = len(set(zip(c_rows.tolist(), c_cols.tolist(), strict=True)))
    return Integration(
        agent_cell=agent_cell,
        mapped_points=len(rows),
        new_obstacle_cells=new_obstacle,
        new_explored_cells=new_explored,
        invalid_depth_px=clean.nonfinite_px + clean.negative_px,
        collision_cells=marked,
    )


def _set_cells(grid: npt.NDArray[np.bool_], rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]) -> int:
    """Set cells True; returns how many distinct cells were newly set."""
    if len(rows) == 0:
        return 0
    was = grid[rows, cols]
    fresh_rows, fresh_cols = rows[~was], cols[~was]
    if len(fresh_rows) == 0:
        return 0
    flat = np.unique(fresh_rows * grid.shape[1] + fresh_cols)
    grid.flat[flat] = True
    return len(flat)
