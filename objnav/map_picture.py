"""The one way the agent's layout map is drawn for people, with one palette.

The mapper's ``/map.png``, the planner's debug picture and the orchestrator's pictures (the
episode summary, the animation, the viewer) all start from :func:`layout_image` and take their
colours from :data:`PALETTE_BGR` (OpenCV order) or :data:`PALETTE_RGB` (the same colours, RGB)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from objnav.grids import BoolGrid

Colour = tuple[int, int, int]
Image8 = npt.NDArray[np.uint8]
"""(H, W, 3) uint8 picture."""

PALETTE_BGR: dict[str, Colour] = {
    "unknown": (235, 235, 235),
    "explored": (250, 226, 200),
    "obstacle": (60, 60, 60),
    "collision": (40, 40, 220),
    "blocked": (110, 110, 110),  # free but too close to an obstacle for the planner
    "object": (40, 170, 40),
    "goal": (40, 170, 40),
    "path": (0, 140, 255),
    "agent": (200, 80, 0),
    "short_term_goal": (0, 220, 255),
    "fov": (120, 200, 120),
}
PALETTE_RGB: dict[str, Colour] = {name: (r, g, b) for name, (b, g, r) in PALETTE_BGR.items()}


def layout_image(explored: BoolGrid, obstacle: BoolGrid, collision: BoolGrid, *, rgb: bool = False) -> Image8:
    """(H, W, 3) picture of the map's channels (all (H, W)): unknown, explored floor, obstacles,
    collision cells, in that order of precedence; BGR unless ``rgb``."""
    palette = PALETTE_RGB if rgb else PALETTE_BGR
    image = np.empty((*obstacle.shape, 3), np.uint8)
    image[:] = palette["unknown"]
    image[explored] = palette["explored"]
    image[obstacle] = palette["obstacle"]
    image[collision] = palette["collision"]
    return image


def draw_agent(
    image: Image8,
    centre_px: tuple[int, int],
    heading_rad: float,
    radius_px: int,
    reach_px: int,
    thickness_px: int,
    *,
    rgb: bool = False,
) -> None:
    """The agent as a disc at ``centre_px`` (x, y) with a heading line of ``reach_px``."""
    colour = (PALETTE_RGB if rgb else PALETTE_BGR)["agent"]
    tip = (
        int(centre_px[0] + reach_px * math.cos(heading_rad)),
        int(centre_px[1] - reach_px * math.sin(heading_rad)),
    )
    cv2.line(image, centre_px, tip, colour, thickness_px)
    cv2.circle(image, centre_px, radius_px, colour, -1)


def encode_png(image_bgr: Image8) -> bytes:
    """PNG bytes of a BGR picture."""
    ok, data = cv2.imencode(".png", image_bgr)
    if not ok:  # cv2 fails only on invalid images, which these renderers never make
        raise RuntimeError("PNG encoding failed")
    return bytes(data.tobytes())
