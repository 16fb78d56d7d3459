"""The map as a picture for people: obstacles, explored area, frontiers by score, agent, FOVs."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Pose
from objnav.layout_map import LayoutMap
from services.mapper.core.context import View, fov_mask
from services.mapper.core.frontiers import FrontierChain

UNKNOWN_BGR = (235, 235, 235)
EXPLORED_BGR = (250, 226, 200)
OBSTACLE_BGR = (60, 60, 60)
COLLISION_BGR = (40, 40, 220)
OBJECT_BGR = (40, 170, 40)
AGENT_BGR = (200, 80, 0)
FOV_BGR = np.array([120, 200, 120], float)
FOV_ALPHA = 0.35


def render_map(
    layout: LayoutMap,
    pose: Pose | None,
    frontiers: Sequence[FrontierChain] = (),
    views: Sequence[View] = (),
    view_range_m: float = 3.0,
    object_cells: npt.NDArray[np.int64] | None = None,
    window: tuple[int, int, int] | None = None,
    scale: int = 1,
) -> npt.NDArray[np.uint8]:
    """BGR image (H, W, 3) of the map or of ``window = (top, left, size)``.

    Frontiers are coloured by rank (best: yellow, worst: purple, a viridis ramp);
    ``views`` are drawn as translucent field-of-view triangles of ``view_range_m``.
    """
    geo = layout.geometry
    top, left, size = window or (0, 0, geo.size_cells)
    box = np.s_[top : top + size, left : left + size]
    image = np.empty((size, size, 3), np.uint8)
    image[:] = UNKNOWN_BGR
    image[layout.explored[box]] = EXPLORED_BGR
    for view in views:
        mask, m_top, m_left = fov_mask(view, view_range_m, geo)
        canvas = np.zeros((geo.size_cells, geo.size_cells), bool)
        canvas[m_top : m_top + mask.shape[0], m_left : m_left + mask.shape[1]] = mask
        covered = canvas[box]
        blended = image[covered] * (1 - FOV_ALPHA) + FOV_BGR * FOV_ALPHA
        image[covered] = blended.astype(np.uint8)
    image[layout.obstacle[box]] = OBSTACLE_BGR
    image[layout.collision[box]] = COLLISION_BGR
    if object_cells is not None and len(object_cells):
        rows, cols = np.divmod(object_cells, geo.size_cells)
        inside = (rows >= top) & (rows < top + size) & (cols >= left) & (cols < left + size)
        image[rows[inside] - top, cols[inside] - left] = OBJECT_BGR
    ramp = cv2.applyColorMap(np.linspace(255, 0, max(len(frontiers), 1)).astype(np.uint8)[:, None], 16)
    for frontier, colour in zip(frontiers, ramp[:, 0], strict=False):
        rows, cols = frontier.rows - top, frontier.cols - left
        inside = (rows >= 0) & (rows < size) & (cols >= 0) & (cols < size)
        image[rows[inside], cols[inside]] = colour
    if scale > 1:
        image = np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)
    if pose is not None:
        row, col = geo.cell_of(pose.x_m, pose.y_m)
        centre = (int((col - left + 0.5) * scale), int((row - top + 0.5) * scale))
        radius = max(2, int(0.18 / geo.cell_size_m * scale))
        tip = (
            int(centre[0] + 2 * radius * math.cos(pose.heading_rad)),
            int(centre[1] - 2 * radius * math.sin(pose.heading_rad)),
        )
        cv2.circle(image, centre, radius, AGENT_BGR, -1)
        cv2.line(image, centre, tip, AGENT_BGR, max(1, scale // 2))
    return image


def encode_png(image: npt.NDArray[np.uint8]) -> bytes:
    ok, data = cv2.imencode(".png", image)
    if not ok:  # cv2 fails only on invalid images, which render_map never makes
        raise RuntimeError("PNG encoding failed")
    return bytes(data.tobytes())
