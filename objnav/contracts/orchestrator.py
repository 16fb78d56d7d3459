"""Orchestrator contracts: episode specs and results, runs, live episode state."""

from __future__ import annotations

from enum import StrEnum
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from objnav.contracts.common import GOAL_CATEGORIES, Identifier
from objnav.contracts.sim import SCENE_ID_PATTERN, ScenePose
from objnav.errors import register_codes

MAX_RUN_EPISODES = 100_000
"""Most episodes one run may hold (every scene x goal x episode x policy, given episodes included)."""
MAX_RUN_SCENES = 10_000
"""Most distinct scenes of one run (a range or a comma list, after de-duplication)."""
MAX_SCENES_TEXT_CHARS = 400_000


class Policy(StrEnum):
    LLM_FRONTIER = "llm-frontier"
    """The thesis: frontiers described by their field-of-view observations, scored by the LM."""
    NEAREST_FRONTIER = "nearest-frontier"
    """Frontier-based baseline: the cost-utility best frontier, no language."""
    RANDOM_MAP_SAMPLE = "random-map-sample"
    """A random long-term goal on the map, resampled when reached or unreachable."""
    RANDOM_WALK = "random-walk"
    """Random actions."""
    RANDOM_RGB = "random-rgb"
    """Ablation: each frontier described by randomly chosen observations of the episode."""
    ITEM_LLM = "item-llm"
    """L3MVN-style: each frontier described by the objects localised on the map near it."""
    LLM_MAX_SCORE = "llm-max-score"
    """As llm-frontier, but the frontier with the highest goal probability is chosen, without the
    thesis's thresholds (unscored frontiers only when none is scored; ties by cost-utility)."""
    LLM_VALUE = "llm-value"
    """Every frontier valued from its views (a value map), its room's and nearby objects, rooms seen
    without the goal discounted; the highest value ratio x cost-utility (docs/orchestrator.md)."""
    LLM_VALUE_RANDOM_RGB = "llm-value-random-rgb"
    """Ablation of llm-value: every context's objects come from randomly chosen observations."""


class DetectorKind(StrEnum):
    YOLO = "yolo"
    GROUND_TRUTH = "ground-truth"


class OrchestratorError(StrEnum):
    INVALID_SCENE = "INVALID_SCENE"
    UNKNOWN_GOAL = "UNKNOWN_GOAL"
    UNKNOWN_POLICY = "UNKNOWN_POLICY"
    BAD_RANGE = "BAD_RANGE"
    RUN_NOT_FOUND = "RUN_NOT_FOUND"
    EPISODE_NOT_FOUND = "EPISODE_NOT_FOUND"
    DUPLICATE_EPISODE = "DUPLICATE_EPISODE"
    """Two given episodes of one scene share an episode id (their results would share a key)."""
    RESTORE_INVALID = "RESTORE_INVALID"
    """A line of a ``--restore`` results file is not an episode result."""
    RESTORE_MISMATCH = "RESTORE_MISMATCH"
    """A restored result is not an episode of this run (another run's file, or another start)."""
    RUN_TOO_LARGE = "RUN_TOO_LARGE"
    """The run would hold more than MAX_RUN_EPISODES episodes (or MAX_RUN_SCENES scenes)."""


register_codes(
    {
        OrchestratorError.INVALID_SCENE: 422,
        OrchestratorError.UNKNOWN_GOAL: 422,
        OrchestratorError.UNKNOWN_POLICY: 422,
        OrchestratorError.BAD_RANGE: 422,
        OrchestratorError.RUN_NOT_FOUND: 404,
        OrchestratorError.EPISODE_NOT_FOUND: 404,
        OrchestratorError.DUPLICATE_EPISODE: 422,
        OrchestratorError.RESTORE_INVALID: 422,
        OrchestratorError.RESTORE_MISMATCH: 422,
        OrchestratorError.RUN_TOO_LARGE: 422,
    }
)


GOAL_MIN_FRAMES = 2
"""A goal instance is gone to (and stopped at) only once it was detected in this many frames. In the
Gibson run of record (which went at first sight), 42 of the 70 stops far from the goal (231 episodes,
5 policies, yolo) had come from a goal category seen in a single frame, and none of its 59 successes."""


class StopRule(StrEnum):
    VERIFIED = "verified"
    """Stop only at a goal instance re-detected in view within the success distance by depth; a goal
    that vanishes on approach is dropped (services/orchestrator/core/stop_check.py)."""
    PLANNER = "planner"
    """Stop as soon as the planner reaches the goal's map cells (the rule before issue 19)."""


class StopReason(StrEnum):
    """Why an episode ended (``EpisodeResult.stop_reason``)."""

    VERIFIED_GOAL = "verified-goal"
    """``stop`` at a goal re-detected in view within the success distance."""
    BLOCKED_GOAL = "blocked-goal"
    """``stop`` where the way closer was blocked, at a goal re-detected in view within the
    success distance (services/orchestrator/core/stop_check.py)."""
    PLANNER_STOP = "planner-stop"
    """``stop`` where the planner reached the goal's map cells (stop rule ``planner``)."""
    MAX_STEPS = "max-steps"
    """The step limit."""
    SYSTEM_FAILURE = "system-failure"
    """A service failed after its retries (``failure_reason``)."""


class EpisodeSpec(BaseModel):
    scene: str
    goal: str
    episode_index: int = Field(0, ge=0)
    policy: Policy = Policy.LLM_FRONTIER
    detector: DetectorKind = DetectorKind.YOLO
    seed: int = Field(0, description="Seed of the policy's own randomness.")
    max_steps: int = Field(500, ge=1, le=5000)
    start_scene: ScenePose | None = Field(
        None,
        description="Explicit start (scene frame), e.g. an episode file's; default: drawn from the index.",
    )
    file_episode_id: str | None = Field(
        None, max_length=200, description="The episode's id in its episode file (Habitat's episode_id)."
    )
    goal_min_frames: int = Field(
        GOAL_MIN_FRAMES,
        ge=1,
        le=100,
        description="Go to a goal instance only once it was detected in this many frames (1: first sight).",
    )
    stop_rule: StopRule = Field(
        StopRule.VERIFIED,
        description="'verified' (re-detected in view, in range) or 'planner' (the rule before issue 19).",
    )

    @property
    def episode_key(self) -> str:
        """Unique within a run and stable across re-runs: a given start is named by its file's
        episode id (or, without one, by the start itself), a drawn one by its index."""
        if self.start_scene is None:
            which = str(self.episode_index)
        elif self.file_episode_id is not None:
            which = f"file-{self.file_episode_id}"
        else:
            s = self.start_scene
            which = f"start-{s.x_m:.3f},{s.y_m:.3f},{s.yaw_rad:.4f}"
        return f"{self.scene}/{self.goal}/{which}/{self.policy.value}/{self.detector.value}"


class EpisodeResult(BaseModel):
    """One record per finished episode (``result.json``, a line of ``results.jsonl``)."""

    episode_key: str
    episode_id: str
    scene: str
    goal: str
    episode_index: int
    policy: Policy
    detector: DetectorKind
    success: bool
    spl: float
    dtg_m: float
    steps: int
    path_length_m: float
    geodesic_start_m: float
    collisions: int = 0
    goal_seen_at_step: int | None = None
    decisions: int = 0
    failure_reason: str | None = Field(
        None, description="A system failure (service down after retries): not a navigation failure."
    )
    wall_time_s: float
    step_time_ms_median: float
    timings_ms: dict[str, float] = Field(
        default_factory=dict, description="Median time per call, per service."
    )
    protocol: str = "objnav-procgen"
    start_scene: ScenePose | None = Field(
        None, description="Where the sim started the episode (scene frame), drawn or given."
    )
    file_episode_id: str | None = Field(None, description="The episode's id in its episode file, if any.")
    goal_min_frames: int | None = Field(
        None, description="The spec's goal_min_frames; None in records written before it existed (1)."
    )
    max_steps: int | None = Field(
        None, description="The spec's step budget; None in records written before it was recorded."
    )
    stop_rule: StopRule | None = Field(
        None, description="The spec's stop rule; None in records written before it existed ('planner')."
    )
    stop_reason: StopReason | None = Field(
        None, description="Why the episode ended; None in records written before it was recorded."
    )
    goals_dropped: int = Field(0, description="Goal instances dropped because they vanished on approach.")

    @field_validator("dtg_m", "geodesic_start_m", mode="before")
    @classmethod
    def _unknown_distance(cls, value: Any) -> Any:
        """JSON writes an unknown distance (NaN: no metrics) as null; read it back as NaN."""
        return float("nan") if value is None else value


_SCENE_ITEM = SCENE_ID_PATTERN[1:-1]
SCENES_TEXT_PATTERN = (
    rf"^(\s*procgen:\d+-\d+\s*|[\s,]*{_SCENE_ITEM}(\s*,[\s,]*{_SCENE_ITEM})*[\s,]*)$"
)
"""What ``RunRequest.scenes`` may hold (else 422 INVALID_SCENE): a range, or a comma list of ids."""
_GOAL_ITEM = "(" + "|".join(GOAL_CATEGORIES) + ")"
GOALS_TEXT_PATTERN = rf"^(\s*all\s*|[\s,]*{_GOAL_ITEM}(\s*,[\s,]*{_GOAL_ITEM})*[\s,]*)$"
"""What ``RunRequest.goals`` may hold (else 422 UNKNOWN_GOAL)."""


class RunRequest(BaseModel):
    model_config = ConfigDict(  # "give scenes, episodes, or both" (the validator below), documented
        json_schema_extra={
            "anyOf": [
                {"required": ["scenes"], "properties": {"scenes": {"type": "string"}}},
                {"required": ["episodes"], "properties": {"episodes": {"type": "array", "minItems": 1}}},
            ]
        }
    )

    scenes: str | None = Field(
        None,
        max_length=MAX_SCENES_TEXT_CHARS,
        description="'procgen:A-B' (inclusive) or a comma list of scene ids (duplicates count once; at most "
        f"{MAX_RUN_SCENES} scenes); optional with episodes.",
        json_schema_extra={"pattern": SCENES_TEXT_PATTERN},
    )
    goals: str = Field(
        "all",
        max_length=1000,
        description="'all' or a comma list of goal categories (for scenes only).",
        json_schema_extra={"pattern": GOALS_TEXT_PATTERN},
    )
    episodes_per_goal: int = Field(1, ge=1, le=1000, description="Drawn episodes per (scene, goal).")
    episodes: list[dict[str, Any]] | None = Field(
        None,
        max_length=MAX_RUN_EPISODES,
        description=(
            "Habitat ObjectNav episodes run exactly as given, each with scene_id "
            "('gibson_semantic/<House>.glb'), start_position [x, y, z], start_rotation [w, x, y, z], "
            "object_category, and optionally episode_id, object_id, floor_id (the 'episodes' list of a "
            "Habitat file). Every episode is checked before anything is queued."
        ),
    )
    episodes_source: str | None = Field(
        None,
        max_length=300,
        description="Where episodes came from ('objnav eval' sets '<file name> sha256:<hex>'); in errors.",
    )
    policies: list[Policy] = Field(
        default_factory=lambda: [Policy.LLM_FRONTIER],
        min_length=1,
        max_length=len(Policy),
        description="Distinct policies; every episode is run with each.",
        json_schema_extra={"uniqueItems": True},
    )
    detector: DetectorKind = DetectorKind.YOLO
    max_steps: int = Field(500, ge=1, le=5000)
    goal_min_frames: int = Field(
        GOAL_MIN_FRAMES, ge=1, le=100, description="Frames a goal instance needs before the agent goes to it."
    )
    stop_rule: StopRule = Field(StopRule.VERIFIED, description="EpisodeSpec.stop_rule of every episode.")
    run_id: Identifier | None = Field(
        None, description="Default: derived from the request (re-running resumes)."
    )

    @model_validator(mode="after")
    def _something_to_run(self) -> RunRequest:
        if not self.scenes and not self.episodes:
            raise ValueError("give scenes, episodes, or both")
        if len(set(self.policies)) != len(self.policies):
            raise ValueError("policies must be distinct")
        return self


class RunStatus(BaseModel):
    run_id: str
    total: int
    finished: int
    remaining_in_queue: int
    summary: dict[str, dict[str, Any]]
    table_md: str


class LiveEpisode(BaseModel):
    """What the episode loop publishes after every step (``objnav:episode:{id}:live``)."""

    episode_id: str
    spec: EpisodeSpec
    step: int
    pose: dict[str, float]
    current_goal: dict[str, Any] | None
    distance_travelled_m: float
    done: bool
    frame_key: str | None = Field(None, description="The step's frame (RGB at /viewer/frames/<id>.png).")
    detections: list[dict[str, Any]] = Field(default_factory=list, description="In the step's frame.")
    decision: dict[str, Any] | None = Field(
        None, description="The latest frontier decision: offered frontiers, objects, context, scores, rule."
    )
    decisions: int = 0
    path_xy_m: list[tuple[float, float]] = Field(default_factory=list, description="Episode frame.")
    collisions: int = 0
    goal_seen_at_step: int | None = None
    last_action: str | None = None
    updated_at_s: float | None = Field(None, description="Unix time of the update.")
    result: dict[str, Any] | None = Field(None, description="success, spl, dtg_m once the episode ended.")
