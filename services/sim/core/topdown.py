"""The top-down picture of an episode: rooms, walls, objects, the goal's view points, the path."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from services.sim.core.navgrid import NavGrid
from services.sim.core.scene import Scene

PIXELS_PER_CELL = 2
ROOM_BGR: dict[str, tuple[int, int, int]] = {
    "living room": (200, 230, 250),
    "kitchen": (200, 250, 230),
    "dining room": (220, 240, 200),
    "bedroom": (245, 220, 220),
    "bathroom": (250, 245, 200),
    "office": (230, 210, 240),
    "hallway": (225, 225, 225),
}
GOAL_BGR = (40, 40, 220)
OBJECT_BGR = (120, 120, 120)
VIEW_POINT_BGR = (150, 150, 255)
PATH_BGR = (200, 90, 20)


def draw_topdown(
    scene: Scene,
    nav: NavGrid,
    goal: str | None = None,
    view_points: npt.NDArray[np.bool_] | None = None,
    path_xy: list[tuple[float, float]] | None = None,
    heading_rad: float | None = None,
) -> npt.NDArray[np.uint8]:
    """(H, W, 3) BGR image; +x right, +y up; scale PIXELS_PER_CELL pixels per grid cell."""
    frame = nav.frame
    img = np.full((*frame.shape, 3), 255, np.uint8)
    img[nav.floor] = (235, 235, 235)
    for room in scene.rooms:
        px = np.round(frame.pixels_of(np.asarray(room.polygon_xy))).astype(np.int32)
        cv2.fillPoly(img, [px], ROOM_BGR.get(room.kind, (235, 235, 235)))
    img[nav.floor & ~nav.free] = (90, 90, 90)
    if view_points is not None:
        img[view_points] = (0.5 * img[view_points] + 0.5 * np.array(VIEW_POINT_BGR)).astype(np.uint8)
    scaled = cv2.resize(img, None, fx=PIXELS_PER_CELL, fy=PIXELS_PER_CELL, interpolation=cv2.INTER_NEAREST)
    img = np.asarray(scaled, np.uint8)
    scale = PIXELS_PER_CELL
    for obj in scene.objects:
        px = np.round(frame.pixels_of(obj.box.corners_xy()) * scale).astype(np.int32)
        colour = GOAL_BGR if obj.category == goal else OBJECT_BGR
        cv2.polylines(img, [px], True, colour, 2 if obj.category == goal else 1)
    for room in scene.rooms:
        cx, cy = np.asarray(room.polygon_xy).mean(axis=0)
        col, row = frame.pixels_of(np.array([[cx, cy]]))[0] * scale
        cv2.putText(img, room.kind, (int(col) - 30, int(row)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (60, 60, 60), 1)
    if path_xy:
        pts = np.round(frame.pixels_of(np.asarray(path_xy)) * scale).astype(np.int32)
        cv2.polylines(img, [pts], False, PATH_BGR, 2)
        cv2.circle(img, tuple(int(v) for v in pts[0]), 5, (0, 160, 0), -1)
        tip = pts[-1]
        cv2.circle(img, (int(tip[0]), int(tip[1])), 5, PATH_BGR, -1)
        if heading_rad is not None:
            end = tip + np.round(14 * np.array([np.cos(heading_rad), -np.sin(heading_rad)])).astype(np.int32)
            cv2.line(img, (int(tip[0]), int(tip[1])), (int(end[0]), int(end[1])), PATH_BGR, 2)
    return img

