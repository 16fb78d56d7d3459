"""A picture of one plan for people: distance field, obstacles, collisions, path, goal, agent."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from objnav.grids import BoolGrid
from objnav.map_picture import PALETTE_BGR, draw_agent, encode_png
from services.planner.core.planner import Plan

MAX_SIDE_PX = 720


def render_plan(plan: Plan, obstacle: BoolGrid, collision: BoolGrid, heading_rad: float) -> bytes:
    """PNG of the plan's window; the field shades traversable cells from near (dark) to far (light).

    ``obstacle`` and ``collision`` are the full map channels; the plan carries its window's field.
    """
    assert plan.field is not None and plan.traversable is not None
    r0, c0, r1, c1 = plan.window
    field = plan.field
    finite = np.isfinite(field)
    top = float(field[finite].max()) if finite.any() else 1.0
    shade = np.zeros(field.shape, np.uint8)
    shade[finite] = (50 + 205 * field[finite] / max(top, 1.0)).astype(np.uint8)
    image: npt.NDArray[np.uint8] = np.asarray(cv2.applyColorMap(shade, cv2.COLORMAP_VIRIDIS), np.uint8)
    image[~finite] = (200, 200, 200)
    image[~plan.traversable] = PALETTE_BGR["blocked"]
    image[obstacle[r0:r1, c0:c1]] = PALETTE_BGR["obstacle"]
    image[collision[r0:r1, c0:c1]] = PALETTE_BGR["collision"]
    image[finite & (field == 0)] = PALETTE_BGR["goal"]
    scale = max(1, MAX_SIDE_PX // max(image.shape[:2]))
    image = np.asarray(cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), np.uint8)

    def px(cell: tuple[int, int]) -> tuple[int, int]:
        return int((cell[1] - c0 + 0.5) * scale), int((cell[0] - r0 + 0.5) * scale)

    if len(plan.path) > 1:
        points = np.array([px(c) for c in plan.path], np.int32).reshape(-1, 1, 2)
        thickness = max(1, scale // 2)
        cv2.polylines(image, [points], isClosed=False, color=PALETTE_BGR["path"], thickness=thickness)
    if plan.short_term_goal is not None:
        cv2.circle(image, px(plan.short_term_goal), max(2, scale), PALETTE_BGR["short_term_goal"], -1)
    radius = max(3, 2 * scale)
    draw_agent(image, px(plan.agent_cell), heading_rad, radius, 3 * radius, max(2, scale // 2))
    return encode_png(image)
