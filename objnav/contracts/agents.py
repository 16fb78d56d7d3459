"""Robot step API (``/v1/agents``): a robot opens a session, then sends one frame and pose per step.

A step is a ``multipart/form-data`` body with these parts:

- ``meta``: JSON, :class:`AgentStepMeta` (the step index, the pose, whether the last move collided);
- ``rgb``: (H, W, 3) uint8, as ``application/x-objnav-array`` or an 8-bit RGB ``image/png``;
- ``depth``: (H, W) float32 metres (planar, 0 = no reading) as ``application/x-objnav-array``,
  or a 16-bit grayscale ``image/png`` in millimetres (0 = no reading);
- ``semantic`` (only with the ``ground-truth`` detector): (H, W) int32 instance ids, with the
  instances' categories in ``meta.instance_categories``.

H and W are the session camera's ``height_px`` and ``width_px``.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any

from pydantic import BaseModel, Field

from objnav.contracts.common import GOAL_CATEGORIES, Action, Camera, Pose
from objnav.contracts.orchestrator import GOAL_MIN_FRAMES, DetectorKind, Policy, StopRule
from objnav.contracts.planner import Goal
from objnav.errors import register_codes

AGENT_STEP_PARTS = ("meta", "rgb", "depth", "semantic")
DEPTH_PNG_M_PER_UNIT = 0.001
"""A 16-bit depth PNG holds millimetres."""


class AgentError(StrEnum):
    AGENT_NOT_FOUND = "AGENT_NOT_FOUND"
    """No such session here (never opened, closed, expired, or the orchestrator restarted)."""
    STEP_OUT_OF_ORDER = "STEP_OUT_OF_ORDER"
    """The step's index is not the next one the session expects."""
    STEP_IN_PROGRESS = "STEP_IN_PROGRESS"
    """Another step of the same session is being processed."""
    AGENT_FINISHED = "AGENT_FINISHED"
    """The session already answered ``stop`` or used its step budget."""
    AGENT_FAILED = "AGENT_FAILED"
    """A service failed in the middle of an earlier step: the session's map is no longer reliable."""
    TOO_MANY_AGENTS = "TOO_MANY_AGENTS"
    """Every session slot is busy (``OBJNAV_ORCHESTRATOR_MAX_AGENTS``); close one or wait."""
    BAD_STEP_BODY = "BAD_STEP_BODY"
    """A step body without the parts it needs, or with a part of the wrong kind."""


register_codes(
    {
        AgentError.AGENT_NOT_FOUND: 404,
        AgentError.STEP_OUT_OF_ORDER: 409,
        AgentError.STEP_IN_PROGRESS: 409,
        AgentError.AGENT_FINISHED: 409,
        AgentError.AGENT_FAILED: 409,
        AgentError.TOO_MANY_AGENTS: 429,
        AgentError.BAD_STEP_BODY: 422,
    }
)


class AgentRequest(BaseModel):
    """``POST /v1/agents``: what the robot looks for, with which camera, and how to explore."""

    goal: str = Field(
        description="Goal category: chair, couch, potted plant, bed, toilet, tv (else 422 UNKNOWN_GOAL).",
        json_schema_extra={"enum": list(GOAL_CATEGORIES)},
    )
    camera: Camera = Field(default_factory=Camera, description="The robot's RGB-D camera (pinhole).")
    policy: Policy = Policy.LLM_FRONTIER
    detector: DetectorKind = Field(
        DetectorKind.YOLO, description="yolo: the detector service; ground-truth needs a semantic part."
    )
    seed: int = Field(0, description="Seed of the policy's own randomness.")
    max_steps: int = Field(500, ge=1, le=5000, description="Actions the session may answer.")
    goal_min_frames: int = Field(GOAL_MIN_FRAMES, ge=1, le=100)
    stop_rule: StopRule = Field(
        StopRule.VERIFIED,
        description="'verified': stop at a goal re-detected within 1 m; 'planner': the rule before issue 19.",
    )


class AgentInfo(BaseModel):
    agent_id: str
    request: AgentRequest
    next_step: int = Field(description="Index the next step must carry.")
    done: bool = Field(description="The session answered stop or used its step budget.")
    failed: str | None = Field(None, description="Why the session failed, if it did.")


class AgentStepMeta(BaseModel):
    """The ``meta`` part of a step."""

    step: int = Field(ge=0, le=5000, description="0 for the first frame, then +1 per action executed.")
    pose: Pose = Field(description="Episode frame: origin at the start, x ahead, y left, heading CCW.")
    collided: bool = Field(False, description="The last move_forward was blocked (bumper, no progress).")
    instance_categories: dict[str, str] | None = Field(
        None, description="ground-truth detector only: {instance id: category} of the semantic part."
    )


class AgentStepResponse(BaseModel):
    agent_id: str
    step: int
    action: Action = Field(description="What the robot does next (docs/robot.md).")
    done: bool = Field(description="No further step is accepted (stop, or the step budget is used).")
    current_goal: Goal | None = Field(None, description="The long-term goal being planned to (map cells).")
    goal_seen: bool = Field(description="The goal category has been confirmed on the map.")
    goal_seen_at_step: int | None = None
    chosen_frontier: str | None = Field(None, description="Id of the frontier being explored, if any.")
    decision: dict[str, Any] | None = Field(
        None, description="This step's frontier decision (offered frontiers, scores, rule), if one was made."
    )
    detections: int = Field(description="Objects detected in this step's frame.")
    frame_key: str
    step_ms: float = Field(description="Time the orchestrator spent on the step.")
