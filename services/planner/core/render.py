"""A picture of one plan for people: distance field, obstacles, collisions, path, goal, agent."""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from services.planner.core.grid import BoolGrid
from services.planner.core.planner import Plan

MAX_SIDE_PX = 720
# BGR colours
OBSTACLE = (40, 40, 40)
BLOCKED = (110, 110, 110)
COLLISION = (0, 0, 230)
GOAL = (60, 200, 60)
PATH = (255, 255, 255)
AGENT = (255, 120, 0)
HEADING = (255, 0, 255)
STG = (0, 220, 255)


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
    image[~plan.traversable] = BLOCKED
    image[obstacle[r0:r1, c0:c1]] = OBSTACLE
    image[collision[r0:r1, c0:c1]] = COLLISION
    image[finite & (field == 0)] = GOAL
    scale = max(1, MAX_SIDE_PX // max(image.shape[:2]))
    image = np.asarray(cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), np.uint8)

    def px(cell: tuple[int, int]) -> tuple[int, int]:
        return int((cell[1] - c0 + 0.5) * scale), int((cell[0] - r0 + 0.5) * scale)

    if len(plan.path) > 1:
        points = np.array([px(c) for c in plan.path], np.int32).reshape(-1, 1, 2)
        cv2.polylines(image, [points], isClosed=False, color=PATH, thickness=max(1, scale // 2))
    if plan.short_term_goal is not None:
        cv2.circle(image, px(plan.short_term_goal), max(2, scale), STG, -1)
    centre = px(plan.agent_cell)
    radius = max(3, 2 * scale)
    reach = 3 * radius
    tip = (int(centre[0] + reach * math.cos(heading_rad)), int(centre[1] - reach * math.sin(heading_rad)))
    cv2.line(image, centre, tip, HEADING, max(2, scale // 2))
    cv2.circle(image, centre, radius, AGENT, -1)
    ok, png = cv2.imencode(".png", image)
    assert ok
    return png.tobytes()
