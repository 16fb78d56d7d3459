"""Types every service speaks: poses, camera, actions, categories, detections, errors.

Frames of reference
-------------------
*Episode frame*: origin at the agent's start position, ``x_m`` along the start
heading, ``y_m`` to the left, ``heading_rad`` counter-clockwise from +x (GPS +
compass). The sim converts its world frame into this one; a robot does the same
with its odometry. *Map grid*: see :mod:`objnav.geometry` (rows, cols; row 0 at
the top, +x to the right, +y up).
"""

from __future__ import annotations

import math
from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field

GOAL_CATEGORIES: tuple[str, ...] = ("chair", "couch", "potted plant", "bed", "toilet", "tv")
"""The 6 ObjectNav goal categories, in SemExp/Habitat order (``object_id`` indexes it)."""


class Action(StrEnum):
    STOP = "stop"
    MOVE_FORWARD = "move_forward"
    TURN_LEFT = "turn_left"
    TURN_RIGHT = "turn_right"
    LOOK_UP = "look_up"
    LOOK_DOWN = "look_down"


FORWARD_STEP_M = 0.25
TURN_ANGLE_DEG = 30.0
TILT_ANGLE_DEG = 30.0
MAX_EPISODE_STEPS = 500
AGENT_RADIUS_M = 0.18
AGENT_HEIGHT_M = 0.88


class Pose(BaseModel):
    """Agent pose in the episode frame; ``tilt_rad`` > 0 looks up."""

    model_config = ConfigDict(frozen=True)

    x_m: float = Field(allow_inf_nan=False)
    y_m: float = Field(allow_inf_nan=False)
    heading_rad: float = Field(allow_inf_nan=False, description="Counter-clockwise from +x.")
    tilt_rad: float = Field(0.0, ge=-math.pi / 2, le=math.pi / 2, allow_inf_nan=False)


class Camera(BaseModel):
    """Pinhole camera (Habitat ObjectNav defaults). Depth is planar, in metres."""

    model_config = ConfigDict(frozen=True)

    width_px: int = Field(640, gt=0, le=4096)
    height_px: int = Field(480, gt=0, le=4096)
    hfov_deg: float = Field(79.0, gt=1.0, lt=179.0)
    sensor_height_m: float = Field(0.88, gt=0.0, le=3.0)
    min_depth_m: float = Field(0.5, ge=0.0)
    max_depth_m: float = Field(5.0, gt=0.0)

    @property
    def focal_px(self) -> float:
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)


class Detection(BaseModel):
    """One detected object in an image. ``box_xyxy_px``: x1, y1, x2, y2 (pixels, x = column)."""

    category: str
    confidence: float = Field(ge=0.0, le=1.0)
    box_xyxy_px: tuple[float, float, float, float]
    source: str = Field(description="Model that produced it, e.g. 'yolov8n-objnav' or 'ground-truth'.")
    instance_id: int | None = Field(None, description="Semantic instance id (ground-truth only).")


class ErrorBody(BaseModel):
    code: str
    message: str
    details: dict[str, object] = {}


class ErrorResponse(BaseModel):
    """Body of every 4xx/5xx answer."""

    error: ErrorBody
