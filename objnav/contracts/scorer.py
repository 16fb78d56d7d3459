"""Scorer contracts: language descriptions of frontiers and the language-model probability of the goal.

Routes (see docs/scorer.md):

* ``POST /v1/score/descriptions``: :class:`ScoreDescriptionsRequest` -> :class:`ScoreResponse`
* ``POST /v1/score/frontiers``: :class:`ScoreFrontiersRequest` -> :class:`ScoreResponse`
  (frontiers with observation frame keys; detections come from the detector service)
* ``POST /v1/score/frames``: multipart upload -> :class:`ScoreFramesResponse` (offline analysis)
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from pydantic import BaseModel, Field

from objnav.contracts.common import FRAME_KEY_REGEX, Detection
from objnav.errors import register_codes


class ScoreMode(StrEnum):
    THESIS = "thesis"
    """Minus the mean token cross-entropy of each whole sentence, softmax over labels (the thesis)."""
    LABEL = "label"
    """log P(label tokens | context prefix), softmax over labels."""
    LABEL_CALIBRATED = "label-calibrated"
    """``label`` minus the label's log-probability after the object-free prefix (its prior)."""
    EMBEDDING = "embedding"
    """Cosine similarity of the description and each label (all-MiniLM-L6-v2), softmax with a temperature."""
    ENSEMBLE = "ensemble"
    """Product of experts: softmax of the mean of ``label``'s and ``embedding``'s log-probabilities."""


class ScorerError(StrEnum):
    UNKNOWN_MODE = "UNKNOWN_MODE"
    UNKNOWN_MODEL = "UNKNOWN_MODEL"
    EMPTY_LABELS = "EMPTY_LABELS"
    TOO_MANY_LABELS = "TOO_MANY_LABELS"
    BAD_WORD = "BAD_WORD"
    GOAL_NOT_IN_LABELS = "GOAL_NOT_IN_LABELS"
    NO_FRONTIERS = "NO_FRONTIERS"
    TOO_MANY_FRONTIERS = "TOO_MANY_FRONTIERS"
    TOO_MANY_OBJECTS = "TOO_MANY_OBJECTS"
    TOO_MANY_FRAMES = "TOO_MANY_FRAMES"
    DUPLICATE_ID = "DUPLICATE_ID"
    NOT_AN_IMAGE = "NOT_AN_IMAGE"
    FILE_TOO_LARGE = "FILE_TOO_LARGE"
    TOO_MANY_FILES = "TOO_MANY_FILES"
    BAD_UPLOAD = "BAD_UPLOAD"
    MODEL_NOT_LOADED = "MODEL_NOT_LOADED"


register_codes(
    {
        ScorerError.UNKNOWN_MODE: 422,
        ScorerError.UNKNOWN_MODEL: 422,
        ScorerError.EMPTY_LABELS: 422,
        ScorerError.TOO_MANY_LABELS: 422,
        ScorerError.BAD_WORD: 422,
        ScorerError.GOAL_NOT_IN_LABELS: 422,
        ScorerError.NO_FRONTIERS: 422,
        ScorerError.TOO_MANY_FRONTIERS: 422,
        ScorerError.TOO_MANY_OBJECTS: 422,
        ScorerError.TOO_MANY_FRAMES: 422,
        ScorerError.DUPLICATE_ID: 422,
        ScorerError.NOT_AN_IMAGE: 415,
        ScorerError.FILE_TOO_LARGE: 413,
        ScorerError.TOO_MANY_FILES: 413,
        ScorerError.BAD_UPLOAD: 400,
        ScorerError.MODEL_NOT_LOADED: 503,
    }
)


class ScoreOptions(BaseModel):
    """What every scoring request shares. ``mode``/``model`` unset: the service's defaults.

    ``labels`` unset: the 6 goal categories, plus the goal if it is not one of them.
    Given: the goal must be one of them.
    """

    goal: str = Field(min_length=1, max_length=64, examples=["bed"])
    mode: str | None = Field(
        None,
        description="thesis, label, label-calibrated, embedding or ensemble (unset: the default).",
        json_schema_extra={"enum": [*(m.value for m in ScoreMode), None]},
    )
    model: str | None = Field(None, description="Must name the loaded model if given.")
    labels: list[str] | None = Field(None, json_schema_extra={"minItems": 1})  # [] is EMPTY_LABELS


class FrontierObjects(BaseModel):
    id: str = Field(min_length=1, max_length=128)
    objects: list[str] = Field(description="Object words as a detector reports them; repeats count.")


class ScoreDescriptionsRequest(ScoreOptions):
    frontiers: list[FrontierObjects] = Field(json_schema_extra={"minItems": 1})  # else NO_FRONTIERS


class FrontierFrames(BaseModel):
    id: str = Field(min_length=1, max_length=128)
    frame_keys: list[str] = Field(
        description="Observation frames of the frontier (Redis keys or ids).",
        json_schema_extra={"items": {"type": "string", "pattern": FRAME_KEY_REGEX, "maxLength": 141}},
    )


class ScoreFrontiersRequest(ScoreOptions):
    frontiers: list[FrontierFrames] = Field(json_schema_extra={"minItems": 1})  # else NO_FRONTIERS


class ObjectCountOut(BaseModel):
    name: str
    frames: int = Field(description="Frames of the frontier showing it.")
    detections: int
    max_confidence: float


class DescriptionOut(BaseModel):
    objects: list[ObjectCountOut] = Field(description="De-duplicated, ordered, capped.")
    dropped: list[str] = Field(default_factory=list, description="Objects cut by the length cap.")
    per_frame: list[list[str]] = Field(default_factory=list, description="Raw object words per frame.")
    context: str = Field(description="The sentence up to the label, e.g. 'A room containing sink and'.")


class FrontierScore(BaseModel):
    id: str
    goal_probability: float = Field(ge=0.0, le=1.0)
    distribution: dict[str, float] = Field(description="Probability of each label (sums to 1).")
    sentences: list[str] = Field(description="The scored text per label, in label order.")
    description: DescriptionOut
    empty: bool = Field(description="No objects: the distribution is uniform (no evidence).")
    cached: bool = False


class ScoreResponse(BaseModel):
    goal: str
    mode: ScoreMode
    model: str
    labels: list[str]
    frontiers: list[FrontierScore]


class FrameDetections(BaseModel):
    name: str = Field(description="Uploaded file name or frame key.")
    detections: list[Detection]
    image_width_px: int
    image_height_px: int
    cached: bool = False


class GroupScore(BaseModel):
    group: str
    frames: list[FrameDetections]
    score: FrontierScore


class ScoreFramesResponse(BaseModel):
    goal: str
    mode: ScoreMode
    model: str
    labels: list[str]
    detector_model: str | None
    groups: list[GroupScore]


@dataclass(frozen=True)
class UploadedImage:
    """An image file for ``score_frames`` (PNG or JPEG bytes)."""

    name: str
    data: bytes
    content_type: str = "application/octet-stream"


FrameInput = UploadedImage | str
"""One frame of a group: an uploaded image, or the Redis key (or id) of a stored frame."""

RESERVED_FORM_FIELDS = ("goal", "mode", "model", "labels")
"""Multipart fields of ``POST /v1/score/frames`` that are options; every other field is a group."""
