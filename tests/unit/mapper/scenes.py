"""Literal depth images of simple scenes, computed in closed form (no renderer)."""

from __future__ import annotations

import numpy as np

from objnav.contracts.common import Camera


def floor_depth(camera: Camera, tilt_rad: float = 0.0) -> np.ndarray:
    """Planar depth of an endless flat floor (0 where a pixel sees no floor, e.g. above the horizon)."""
    rows = np.arange(camera.height_px, dtype=np.float64)[:, None]
    cy = (camera.height_px - 1) / 2.0
    # direction of a pixel's ray in (forward, up) per unit planar depth, after tilting the camera
    up_cam = -(rows - cy) / camera.focal_px
    down_per_depth = -(np.sin(tilt_rad) + up_cam * np.cos(tilt_rad))
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(down_per_depth > 1e-9, camera.sensor_height_m / down_per_depth, 0.0)
    depth = np.broadcast_to(depth, (camera.height_px, camera.width_px)).astype(np.float32)
    return np.where(depth < camera.max_depth_m, depth, 0.0).astype(np.float32)


def wall_depth(camera: Camera, distance_m: float) -> np.ndarray:
    """A wall facing the (level) camera at ``distance_m``, standing on a floor."""
    floor = floor_depth(camera)
    return np.where((floor > 0) & (floor < distance_m), floor, distance_m).astype(np.float32)
