"""The map as a picture for people: obstacles, explored area, frontiers by score, agent, FOVs."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Pose
from objnav.layout_map import LayoutMap
from objnav.map_picture import PALETTE_BGR, draw_agent, layout_image
from services.mapper.core.context import View, fov_mask
from services.mapper.core.frontiers import FrontierChain

FOV_BGR = np.array(PALETTE_BGR["fov"], float)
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
    obstacle, collision = layout.obstacle[box], layout.collision[box]
    image = layout_image(layout.explored[box], obstacle, collision)
    floor = ~(obstacle | collision)  # views tint what is not an obstacle or a collision
    for view in views:
        mask, m_top, m_left = fov_mask(view, view_range_m, geo)
        canvas = np.zeros((geo.size_cells, geo.size_cells), bool)
        canvas[m_top : m_top + mask.shape[0], m_left : m_left + mask.shape[1]] = mask
        covered = canvas[box] & floor
        blended = image[covered] * (1 - FOV_ALPHA) + FOV_BGR * FOV_ALPHA
        image[covered] = blended.astype(np.uint8)
    if object_cells is not None and len(object_cells):
        rows, cols = np.divmod(object_cells, geo.size_cells)
        inside = (rows >= top) & (rows < top + size) & (cols >= left) & (cols < left + size)
        image[rows[inside] - top, cols[inside] - left] = PALETTE_BGR["object"]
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
        draw_agent(image, centre, pose.heading_rad, radius, 2 * radius, max(1, scale // 2))
    return image
