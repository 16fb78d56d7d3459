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


Segment = tuple[tuple[float, float], tuple[float, float]]


def room_depth(
    camera: Camera,
    x_m: float,
    y_m: float,
    heading_rad: float,
    walls: list[Segment],
    wall_height_m: float = 2.5,
) -> np.ndarray:
    """Planar depth of vertical walls (2-D segments, episode frame) on a flat floor, level camera.

    Each image column casts a horizontal ray; a pixel sees the nearest wall if the
    wall is tall enough at its elevation, else the floor below, else nothing (0).
    """
    cx = (camera.width_px - 1) / 2.0
    cy = (camera.height_px - 1) / 2.0
    f = camera.focal_px
    r = (np.arange(camera.width_px) - cx) / f  # right per unit forward
    angles = heading_rad - np.arctan(r)  # image right is clockwise
    dx, dy = np.cos(angles), np.sin(angles)
    t_hit = np.full(camera.width_px, np.inf)
    for (ax, ay), (bx, by) in walls:
        ex, ey = bx - ax, by - ay
        denom = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((ax - x_m) * ey - (ay - y_m) * ex) / denom
            s = ((ax - x_m) * dy - (ay - y_m) * dx) / denom
        ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (s >= 0) & (s <= 1)
        t_hit = np.where(ok & (t < t_hit), t, t_hit)
    d_wall = t_hit / np.sqrt(1.0 + r**2)  # planar depth of the wall in each column
    rows = np.arange(camera.height_px)[:, None]
    z_wall = camera.sensor_height_m - (rows - cy) / f * d_wall[None, :]
    with np.errstate(divide="ignore"):
        d_floor = np.where(rows > cy, camera.sensor_height_m * f / (rows - cy), np.inf)
    depth = np.where(z_wall >= 0, np.where(z_wall <= wall_height_m, d_wall[None, :], 0.0), d_floor)
    depth = np.where(np.isfinite(depth) & (depth < camera.max_depth_m), depth, 0.0)
    return depth.astype(np.float32)


def box_room(half_m: float, doors: list[tuple[str, float, float]]) -> list[Segment]:
    """Walls of a square room centred on the origin; doors: (side, start, end) along the side.

    Sides are 'east', 'west' (doors given in y) and 'north', 'south' (doors given in x).
    """
    walls: list[Segment] = []
    sides = {
        "east": lambda s: (half_m, s),
        "west": lambda s: (-half_m, s),
        "north": lambda s: (s, half_m),
        "south": lambda s: (s, -half_m),
    }
    for side, point in sides.items():
        cuts = sorted((a, b) for name, a, b in doors if name == side)
        start = -half_m
        for a, b in cuts:
            walls.append((point(start), point(a)))
            start = b
        walls.append((point(start), point(half_m)))
    return walls
