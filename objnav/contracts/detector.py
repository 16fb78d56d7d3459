"""Detector contracts: detect objects in frames stored in Redis or in uploaded images."""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, Field

from objnav.contracts.common import Detection, FrameKey
from objnav.errors import register_codes


class DetectorError(StrEnum):
    NOT_AN_IMAGE = "NOT_AN_IMAGE"
    IMAGE_TOO_LARGE = "IMAGE_TOO_LARGE"
    EMPTY_IMAGE = "EMPTY_IMAGE"
    TOO_MANY_FRAMES = "TOO_MANY_FRAMES"
    MODEL_NOT_LOADED = "MODEL_NOT_LOADED"
    UNKNOWN_BACKEND = "UNKNOWN_BACKEND"
    CORRUPT_IMAGE = "CORRUPT_IMAGE"
    GROUND_TRUTH_UNAVAILABLE = "GROUND_TRUTH_UNAVAILABLE"


register_codes(
    {
        DetectorError.NOT_AN_IMAGE: 415,
        DetectorError.IMAGE_TOO_LARGE: 413,
        DetectorError.EMPTY_IMAGE: 422,
        DetectorError.TOO_MANY_FRAMES: 422,
        DetectorError.MODEL_NOT_LOADED: 503,
        DetectorError.UNKNOWN_BACKEND: 422,
        DetectorError.CORRUPT_IMAGE: 422,
        DetectorError.GROUND_TRUTH_UNAVAILABLE: 422,
    }
)


class DetectRequest(BaseModel):
    frame_key: FrameKey = Field(description="Redis key (or id) of a frame with an `rgb` channel.")


DEFAULT_MAX_BATCH = 32
"""``OBJNAV_DETECTOR_MAX_BATCH``'s default: the most frame keys the OpenAPI document promises."""


class DetectBatchRequest(BaseModel):
    frame_keys: list[FrameKey] = Field(
        min_length=1,
        description=f"At most OBJNAV_DETECTOR_MAX_BATCH ({DEFAULT_MAX_BATCH} by default; "
        "else 422 TOO_MANY_FRAMES).",
        json_schema_extra={"maxItems": DEFAULT_MAX_BATCH},
    )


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


class ModelInfo(BaseModel):
    """``GET /v1/model``: what the detector runs and how its classes map to objnav's categories."""

    backend: str = Field(description="'yolo' or 'ground-truth'.")
    model: str = Field(description="Same string as DetectResponse.model.")
    loaded: bool
    reason: str | None = Field(None, description="Why the model is not loaded (names the weights path).")
    weights_path: str | None = None
    classes: dict[str, str | None] = Field(
        default_factory=dict, description="Model class name -> objnav category (None: dropped)."
    )
    masks: bool = Field(False, description="Detections carry instance masks (Detection.mask).")
    task: str | None = Field(None, description="yolo: what the loaded weights are, 'detect' or 'segment'.")
    confidence_threshold: float | None = None
    image_size_px: int | None = None
    device: str | None = None
    runtime: str | None = Field(None, description="'pytorch' or 'onnx' (onnxruntime), once loaded.")
    runtime_weights_path: str | None = Field(
        None, description="The file the runtime loaded: the weights, or their cached ONNX export."
    )
    runtime_note: str | None = Field(None, description="Why the runtime differs from the one configured.")
