"""The record of one episode (``result.json``, a line of ``results.jsonl``), built in one place.

Both the episode loop (an episode that ran, with or without the simulator's metrics) and the
run worker (an episode that could not start) write their record here, so every record carries
the spec's ``goal_min_frames`` and ``max_steps`` that ``objnav eval --restore`` checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec, StopReason
from objnav.contracts.sim import EpisodeMetrics

NOT_STARTED_EPISODE_ID = "-"
UNKNOWN_PROTOCOL = "unknown"


@dataclass(frozen=True)
class EpisodeProgress:
    """What the loop itself knows of an episode, used where the simulator's metrics are missing."""

    episode_id: str = NOT_STARTED_EPISODE_ID
    steps: int = 0
    distance_m: float = 0.0
    goal_seen_at_step: int | None = None
    decisions: int = 0
    wall_time_s: float = 0.0
    step_time_ms_median: float = 0.0
    timings_ms: Mapping[str, float] = field(default_factory=dict)
    stop_reason: StopReason | None = None
    goals_dropped: int = 0


def episode_result(
    spec: EpisodeSpec,
    metrics: EpisodeMetrics | None,
    progress: EpisodeProgress,
    failure: str | None,
) -> EpisodeResult:
    """The record of ``spec``: the simulator's ``metrics`` where it gave them, otherwise what
    ``progress`` knows (no success, no SPL, an unknown distance to the goal)."""
    return EpisodeResult(
        episode_key=spec.episode_key,
        episode_id=progress.episode_id,
        scene=spec.scene,
        goal=spec.goal,
        episode_index=spec.episode_index,
        policy=spec.policy,
        detector=spec.detector,
        success=bool(metrics and metrics.success),
        spl=metrics.spl if metrics else 0.0,
        dtg_m=metrics.distance_to_goal_m if metrics else float("nan"),
        steps=metrics.steps if metrics else progress.steps,
        path_length_m=metrics.path_length_m if metrics else progress.distance_m,
        geodesic_start_m=metrics.geodesic_start_m if metrics else float("nan"),
        collisions=metrics.collisions if metrics else 0,
        goal_seen_at_step=progress.goal_seen_at_step,
        decisions=progress.decisions,
        failure_reason=failure,
        wall_time_s=progress.wall_time_s,
        step_time_ms_median=progress.step_time_ms_median,
        timings_ms=dict(progress.timings_ms),
        protocol=metrics.protocol if metrics else UNKNOWN_PROTOCOL,
        start_scene=metrics.start_scene if metrics else spec.start_scene,
        file_episode_id=spec.file_episode_id,
        goal_min_frames=spec.goal_min_frames,
        max_steps=spec.max_steps,
        stop_rule=spec.stop_rule,
        stop_reason=StopReason.SYSTEM_FAILURE if failure else progress.stop_reason,
        goals_dropped=progress.goals_dropped,
    )


def not_started_result(spec: EpisodeSpec, failure: str) -> EpisodeResult:
    """The record of an episode the simulator refused to start (e.g. its goal is absent)."""
    return episode_result(spec, None, EpisodeProgress(), failure)
