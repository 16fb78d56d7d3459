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
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from objnav.contracts.masks import MaskRLE
from objnav.keys import ID_PATTERN

GOAL_CATEGORIES: tuple[str, ...] = ("chair", "couch", "potted plant", "bed", "toilet", "tv")
"""The 6 ObjectNav goal categories, in SemExp/Habitat order (``object_id`` indexes it)."""


MAX_ABS_POSITION_M = 10_000.0
"""Largest |x| or |y| of a pose or point (m): far beyond any house, small enough for cell maths."""
MAX_ABS_ANGLE_RAD = 10_000.0
"""Largest |heading| (rad): unwrapped odometry headings are fine, 1e308 is not."""
MAX_ABS_PIXEL = 100_000.0
"""Largest |coordinate| of a box corner (px)."""
MAX_NAME_CHARS = 64
"""Longest category or goal name."""
MAX_ID_CHARS = 128
ID_REGEX = ID_PATTERN.pattern
FRAME_KEY_REGEX = r"^(objnav:frame:)?[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$"

PositionM = Annotated[float, Field(ge=-MAX_ABS_POSITION_M, le=MAX_ABS_POSITION_M, allow_inf_nan=False)]
AngleRad = Annotated[float, Field(ge=-MAX_ABS_ANGLE_RAD, le=MAX_ABS_ANGLE_RAD, allow_inf_nan=False)]
PixelCoord = Annotated[float, Field(ge=-MAX_ABS_PIXEL, le=MAX_ABS_PIXEL, allow_inf_nan=False)]
Identifier = Annotated[str, Field(pattern=ID_REGEX, max_length=MAX_ID_CHARS)]
"""An episode, frame or run id (what :func:`objnav.keys.check_id` accepts)."""
FrameKey = Annotated[str, Field(pattern=FRAME_KEY_REGEX, max_length=141)]
"""A frame id or a full frame key ``objnav:frame:<id>``."""
CategoryName = Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS)]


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

    x_m: PositionM
    y_m: PositionM
    heading_rad: AngleRad = Field(description="Counter-clockwise from +x.")
    tilt_rad: float = Field(0.0, ge=-math.pi / 2, le=math.pi / 2, allow_inf_nan=False)


class Camera(BaseModel):
    """Pinhole camera (Habitat ObjectNav defaults). Depth is planar, in metres."""

    model_config = ConfigDict(frozen=True, allow_inf_nan=False)

    width_px: int = Field(640, gt=0, le=4096)
    height_px: int = Field(480, gt=0, le=4096)
    hfov_deg: float = Field(79.0, gt=1.0, lt=179.0)
    sensor_height_m: float = Field(0.88, gt=0.0, le=3.0)
    min_depth_m: float = Field(0.5, ge=0.0, le=100.0)
    max_depth_m: float = Field(5.0, gt=0.0, le=100.0)

    @property
    def focal_px(self) -> float:
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)


GROUND_TRUTH_SOURCE = "ground-truth"
"""``Detection.source`` of the simulator's ground-truth detector: its masks are the instances' exact
visible pixels (a model's masks are predictions; the mapper tests those against depth)."""


class Detection(BaseModel):
    """One detected object in an image. ``box_xyxy_px``: x1, y1, x2, y2 (pixels, x = column)."""

    model_config = ConfigDict(allow_inf_nan=False)

    category: CategoryName
    confidence: float = Field(ge=0.0, le=1.0)
    box_xyxy_px: tuple[PixelCoord, PixelCoord, PixelCoord, PixelCoord]
    source: str = Field(
        max_length=MAX_ID_CHARS,
        description="Model that produced it, e.g. 'yolov8n-objnav' or 'ground-truth'.",
    )
    instance_id: int | None = Field(
        None, ge=-(2**31), lt=2**31, description="Semantic instance id (ground-truth only)."
    )
    mask: MaskRLE | None = Field(
        None,
        description="The instance's visible pixels (objnav.contracts.masks: row-major RLE over the "
        "frame); None from a box-only model. When present, the mapper localises from it, not the box.",
    )


class ErrorBody(BaseModel):
    code: str
    message: str
    details: dict[str, object] = {}


class ErrorResponse(BaseModel):
    """Body of every 4xx/5xx answer."""

    error: ErrorBody
