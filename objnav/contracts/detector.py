"""Detector contracts: detect objects in frames stored in Redis or in uploaded images."""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, Field

from objnav.contracts.common import Detection
from objnav.errors import register_codes


class DetectorError(StrEnum):
    NOT_AN_IMAGE = "NOT_AN_IMAGE"
    IMAGE_TOO_LARGE = "IMAGE_TOO_LARGE"
    EMPTY_IMAGE = "EMPTY_IMAGE"
    TOO_MANY_FRAMES = "TOO_MANY_FRAMES"
    MODEL_NOT_LOADED = "MODEL_NOT_LOADED"
    UNKNOWN_BACKEND = "UNKNOWN_BACKEND"


register_codes(
    {
        DetectorError.NOT_AN_IMAGE: 415,
        DetectorError.IMAGE_TOO_LARGE: 413,
        DetectorError.EMPTY_IMAGE: 422,
        DetectorError.TOO_MANY_FRAMES: 422,
        DetectorError.MODEL_NOT_LOADED: 503,
        DetectorError.UNKNOWN_BACKEND: 422,
    }
)


class DetectRequest(BaseModel):
    frame_key: str = Field(description="Redis key (or id) of a frame with an `rgb` channel.")


class DetectBatchRequest(BaseModel):
    frame_keys: list[str] = Field(min_length=1)


class DetectResponse(BaseModel):
    frame_key: str | None = Field(None, description="None for an uploaded image.")
    model: str = Field(description="Backend and weights that produced the detections.")
    detections: list[Detection]
    image_width_px: int
    image_height_px: int
    cached: bool = False
    notes: list[str] = Field(default_factory=list, description="e.g. 'converted RGBA to RGB'.")


class DetectBatchResponse(BaseModel):
    results: list[DetectResponse]
