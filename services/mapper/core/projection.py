"""Depth image + pose + camera -> points in the episode frame (pure numpy).

Camera frame used here: ``right`` (image columns grow to the right), ``up``
(image rows grow downwards, so up = -row) and ``forward`` (the planar depth).
The camera is ``tilt_rad`` above the horizontal (positive looks up) at
``sensor_height_m`` over the floor; the agent frame is rotated by
``heading_rad`` (counter-clockwise from +x) and translated to ``(x_m, y_m)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Camera, Pose
from services.mapper.core.errors import bad_depth

FloatArray = npt.NDArray[np.float32]


@dataclass(frozen=True)
class CleanDepth:
    """Depth with every unusable reading set to 0, and how many there were."""

    depth_m: FloatArray
    nonfinite_px: int
    """NaN or infinite values (treated as missing)."""
    negative_px: int
    """Negative values (treated as missing)."""


@dataclass(frozen=True)
class PointsEpisode:
    """Valid depth samples in the episode frame, one entry per sampled pixel.

    ``x_m, y_m``: episode frame; ``z_m``: height above the floor; ``range_m``:
    horizontal distance from the agent; ``column``: index of the sampled image
    column (0 = leftmost), for building the visible fan.
    """

    x_m: FloatArray
    y_m: FloatArray
    z_m: FloatArray
    range_m: FloatArray
    column: npt.NDArray[np.int32]
    columns: int


def clean_depth(depth_m: npt.NDArray[np.generic], camera: Camera) -> CleanDepth:
    """Check the depth image against the camera and zero the unusable readings.

    Parameters
    ----------
    depth_m : ndarray of shape (H, W), float32, metres, planar; 0 = no reading
    camera : the camera that took it (H, W must match ``height_px, width_px``)
    """
    if depth_m.dtype != np.float32 or depth_m.ndim != 2:
        raise bad_depth(
            f"depth must be a 2-D float32 array, got {depth_m.ndim}-D {depth_m.dtype}",
            dtype=str(depth_m.dtype),
            shape=list(depth_m.shape),
        )
    if depth_m.shape != (camera.height_px, camera.width_px):
        raise bad_depth(
            f"depth is {depth_m.shape[0]}x{depth_m.shape[1]} (HxW) but the camera is "
            f"{camera.height_px}x{camera.width_px}",
            shape=list(depth_m.shape),
            camera_shape=[camera.height_px, camera.width_px],
        )
    depth32: FloatArray = depth_m.view(np.float32)
    finite = np.isfinite(depth32)
    nonfinite = int(depth32.size - np.count_nonzero(finite))
    negative = int(np.count_nonzero(depth32 < 0))  # NaN compares False: not counted twice
    clean = depth32  # the common case: nothing to copy
    if nonfinite or negative:
        clean = np.where(finite & (depth32 >= 0), depth32, np.float32(0.0)).astype(np.float32)
    return CleanDepth(clean, nonfinite, negative)


def mapping_stride(camera: Camera, mapping_width_px: int) -> int:
    """Pixel stride that brings the image down to about ``mapping_width_px`` columns."""
    return max(1, round(camera.width_px / mapping_width_px))


def project_pixels(
    depth_m: FloatArray,
    rows_px: npt.NDArray[np.floating],
    cols_px: npt.NDArray[np.floating],
    pose: Pose,
    camera: Camera,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Episode-frame ``(x_m, y_m, z_m)`` of pixels with planar depth ``depth_m`` (same shapes)."""
    focal = camera.focal_px
    cx = (camera.width_px - 1) / 2.0
    cy = (camera.height_px - 1) / 2.0
    forward_cam = depth_m
    right = (cols_px - cx) * depth_m / focal
    up_cam = -(rows_px - cy) * depth_m / focal
    cos_t, sin_t = math.cos(pose.tilt_rad), math.sin(pose.tilt_rad)
    forward = forward_cam * cos_t - up_cam * sin_t
    z_m = camera.sensor_height_m + forward_cam * sin_t + up_cam * cos_t
    cos_h, sin_h = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    x_m = pose.x_m + forward * cos_h + right * sin_h
    y_m = pose.y_m + forward * sin_h - right * cos_h
    return x_m.astype(np.float32), y_m.astype(np.float32), z_m.astype(np.float32)


def depth_to_points(
    depth_m: FloatArray, pose: Pose, camera: Camera, mapping_width_px: int, vision_range_m: float
) -> PointsEpisode:
    """Subsample the (clean) depth, project it, keep points within the vision range.

    Readings at or beyond ``camera.max_depth_m`` carry no position (the sensor
    saturated), so they are dropped like missing ones.
    """
    stride = mapping_stride(camera, mapping_width_px)
    sampled = depth_m[stride // 2 :: stride, stride // 2 :: stride]
    rows_px = np.arange(stride // 2, depth_m.shape[0], stride, dtype=np.float32)[:, None]
    cols_px = np.arange(stride // 2, depth_m.shape[1], stride, dtype=np.float32)[None, :]
    valid = (sampled > 0) & (sampled >= camera.min_depth_m) & (sampled < camera.max_depth_m)
    rr, cc = np.nonzero(valid)
    d = sampled[rr, cc]
    x_m, y_m, z_m = project_pixels(d, rows_px[rr, 0], cols_px[0, cc], pose, camera)
    range_m = np.hypot(x_m - pose.x_m, y_m - pose.y_m).astype(np.float32)
    keep = range_m <= vision_range_m
    return PointsEpisode(
        x_m[keep], y_m[keep], z_m[keep], range_m[keep], cc[keep].astype(np.int32), sampled.shape[1]
    )
