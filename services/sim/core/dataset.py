"""Labelled frames for detector training: varied poses, per-instance boxes from the semantic mask
(or, for segmentation, the outline of each instance's visible pixels).

Boxes are the extent of each instance's visible pixels. A box is dropped when it is tiny
(fewer than ``min_side_px`` on a side or ``min_pixels`` visible pixels) or heavily truncated
by the image border (the object's whole box, projected from its 3-D oriented box, lies
mostly outside the image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from objnav.contracts.common import GOAL_CATEGORIES, Camera
from services.sim.core.agent import AgentState
from services.sim.core.meshes import BUILDERS
from services.sim.core.navgrid import NavGrid
from services.sim.core.scene import Scene, SceneObject

CLASS_NAMES: tuple[str, ...] = GOAL_CATEGORIES + tuple(sorted(set(BUILDERS) - set(GOAL_CATEGORIES)))
"""YOLO class ids: the 6 goal categories first (their ids match ``GOAL_CATEGORIES``), then the rest."""
MIN_SIDE_PX = 10
MIN_PIXELS = 150
MIN_INSIDE_FRACTION = 0.15
TILTS_RAD = (0.0, 0.0, 0.0, -math.pi / 6, math.pi / 6)


@dataclass(frozen=True)
class Box:
    class_id: int
    instance_id: int
    xyxy_px: tuple[int, int, int, int]  # x1, y1 inclusive-exclusive x2, y2

    def yolo_line(self, width_px: int, height_px: int) -> str:
        x1, y1, x2, y2 = self.xyxy_px
        cx, cy = (x1 + x2) / 2 / width_px, (y1 + y2) / 2 / height_px
        w, h = (x2 - x1) / width_px, (y2 - y1) / height_px
        return f"{self.class_id} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}"

    def yolo_segment_line(self, semantic: npt.NDArray[np.int32]) -> str | None:
        """The YOLO segmentation label of this instance: its class and the outline of its visible
        pixels (occluded parts are absent from ``semantic``), normalised x y pairs. An instance seen
        in several parts (a chair's back above a table, a toilet's tank behind its bowl) has every
        part outlined, joined into one polygon by zero-width bridges between the parts' nearest
        points (ultralytics' own rule for COCO instances of several polygons), so the polygon spans
        what the instance's box spans; None when the outline has fewer than 3 points."""
        import cv2  # the sim imports OpenCV and ultralytics only where it writes labels
        from ultralytics.data.converter import merge_multi_segment

        height_px, width_px = semantic.shape
        x1, y1, x2, y2 = self.xyxy_px
        mask = (semantic[y1:y2, x1:x2] == self.instance_id).astype(np.uint8)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        parts = [c.reshape(-1, 2) for c in sorted(contours, key=cv2.contourArea, reverse=True)]
        if not parts:
            return None
        outline = parts[0] if len(parts) == 1 else np.concatenate(merge_multi_segment(parts), axis=0)
        if len(outline) < 3:
            return None
        xs = (outline[:, 0] + x1 + 0.5) / width_px
        ys = (outline[:, 1] + y1 + 0.5) / height_px
        points = " ".join(f"{x:.6f} {y:.6f}" for x, y in zip(xs, ys, strict=True))
        return f"{self.class_id} {points}"


def projected_box(
    obj: SceneObject, state: AgentState, camera: Camera, floor_z_m: float
) -> tuple[float, float, float, float] | None:
    """The object's whole box in pixels (may exceed the image); None if part of it is behind the camera."""
    w, d, h = obj.box.size_m
    local = np.array([[sx * w / 2, sy * d / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0, h)])
    world = local @ obj.box.transform()[:3, :3].T + obj.box.transform()[:3, 3]
    eye = np.array([state.x_m, state.y_m, floor_z_m + camera.sensor_height_m])
    cy, sy = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    ct, st = math.cos(state.tilt_rad), math.sin(state.tilt_rad)
    forward = np.array([cy * ct, sy * ct, st])
    up = np.array([-cy * st, -sy * st, ct])
    right = np.cross(forward, up)
    rel = world - eye
    z = rel @ forward
    if (z < 0.05).any():
        return None
    f = camera.focal_px
    u = camera.width_px / 2 + f * (rel @ right) / z
    v = camera.height_px / 2 - f * (rel @ up) / z
    return float(u.min()), float(v.min()), float(u.max()), float(v.max())


def boxes_from_mask(
    semantic: npt.NDArray[np.int32],
    scene: Scene,
    state: AgentState,
    camera: Camera,
    min_side_px: int = MIN_SIDE_PX,
    min_pixels: int = MIN_PIXELS,
    min_inside: float = MIN_INSIDE_FRACTION,
) -> list[Box]:
    by_id = {o.instance_id: o for o in scene.objects}
    out = []
    counts = np.bincount(semantic.ravel(), minlength=1)
    extents = ndimage.find_objects(semantic)  # one pass for every instance's bounding slices
    for instance_id in np.flatnonzero(counts[1:]) + 1:
        obj = by_id.get(int(instance_id))
        if obj is None or obj.category not in CLASS_NAMES or counts[instance_id] < min_pixels:
            continue
        rows, cols = extents[instance_id - 1]
        x1, y1, x2, y2 = int(cols.start), int(rows.start), int(cols.stop), int(rows.stop)
        if min(x2 - x1, y2 - y1) < min_side_px:
            continue
        at_border = x1 == 0 or y1 == 0 or x2 == camera.width_px or y2 == camera.height_px
        if at_border:
            whole = projected_box(obj, state, camera, scene.floor_z_m)
            if whole is None:
                continue
            area = max(1e-6, (whole[2] - whole[0]) * (whole[3] - whole[1]))
            inside_w = max(0.0, min(whole[2], camera.width_px) - max(whole[0], 0.0))
            inside_h = max(0.0, min(whole[3], camera.height_px) - max(whole[1], 0.0))
            if inside_w * inside_h / area < min_inside:
                continue
        out.append(Box(CLASS_NAMES.index(obj.category), int(instance_id), (x1, y1, x2, y2)))
    return out


def sample_poses(scene: Scene, nav: NavGrid, count: int, rng: np.random.Generator) -> list[AgentState]:
    """Three in four poses look at a random object from 1-4 m in its own room; the rest are
    anywhere, any heading. Tilts are mostly level, some 30 degrees up or down."""
    cells = np.argwhere(nav.navigable)
    if len(cells) == 0:
        return []
    centres = np.array([nav.frame.xy_of(r, c) for r, c in cells])
    rooms = {room.index: np.asarray(room.polygon_xy) for room in scene.rooms}
    poses = []
    for i in range(count):
        tilt = TILTS_RAD[int(rng.integers(len(TILTS_RAD)))]
        if i % 4 != 3 and scene.objects:
            obj = scene.objects[int(rng.integers(len(scene.objects)))]
            dist = np.hypot(*(centres - np.asarray(obj.box.center_xy)).T)
            ok = (dist > 1.0) & (dist < 4.0)
            poly = rooms.get(obj.room_index) if obj.room_index is not None else None
            if poly is not None:
                ok &= ((centres >= poly.min(axis=0)) & (centres <= poly.max(axis=0))).all(axis=1)
            near = np.flatnonzero(ok)
            if near.size:
                x, y = centres[near[int(rng.integers(near.size))]]
                yaw = math.atan2(obj.box.center_xy[1] - y, obj.box.center_xy[0] - x) + rng.normal(0, 0.25)
                poses.append(AgentState(float(x), float(y), float(yaw), tilt))
                continue
        x, y = centres[int(rng.integers(len(centres)))]
        poses.append(AgentState(float(x), float(y), float(rng.uniform(-math.pi, math.pi)), tilt))
    return poses
