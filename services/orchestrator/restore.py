"""Restore a run's finished episodes from its ``results.jsonl`` (``objnav eval --restore FILE``).

A run's results live in Redis. When that Redis is gone (another machine, a lost volume), the
``results.jsonl`` that ``objnav eval`` (or ``--report``) wrote still holds every finished episode.
Restoring it puts those results back, so the same command runs only the episodes that are missing.
Every record is checked first, and nothing is restored unless all are episodes of this run: the
same episode key, for a given start the same start (another episode file with the same ids is
refused), the same ``goal_min_frames`` (1 for records written before it existed) and the same
``max_steps`` (records written before it was recorded cannot be checked for it).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from pydantic import ValidationError

from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec, OrchestratorError, StopRule
from objnav.contracts.sim import ScenePose
from objnav.errors import ObjnavError, first_validation_problem

START_TOLERANCE_M = 1e-6
START_TOLERANCE_RAD = 1e-6
FIRST_SIGHT = 1


def read_results(path: Path) -> list[EpisodeResult]:
    """The records of a ``results.jsonl`` file; a line that is not a result names its number."""
    if not path.is_file():
        raise ObjnavError(OrchestratorError.RESTORE_INVALID, f"{path}: no such file")
    results = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            results.append(EpisodeResult.model_validate_json(line))
        except ValidationError as exc:
            raise ObjnavError(
                OrchestratorError.RESTORE_INVALID,
                f"{path.name} line {number}: not an episode result ({first_validation_problem(exc)})",
            ) from None
    return results


def check_restored(results: Iterable[EpisodeResult], specs: Iterable[EpisodeSpec]) -> list[EpisodeResult]:
    """The results, once each is known to be an episode of the run the specs describe."""
    by_key = {spec.episode_key: spec for spec in specs}
    checked = []
    for result in results:
        spec = by_key.get(result.episode_key)
        if spec is None:
            raise ObjnavError(
                OrchestratorError.RESTORE_MISMATCH,
                f"{result.episode_key!r} is not an episode of this run (a results file of another run?)",
            )
        given, ran = spec.start_scene, result.start_scene
        if given is not None and ran is not None and not _same_start(given, ran):
            raise ObjnavError(
                OrchestratorError.RESTORE_MISMATCH,
                f"{result.episode_key!r} started at ({ran.x_m:.3f}, {ran.y_m:.3f}, {ran.yaw_rad:.4f}), "
                f"this run's episode at ({given.x_m:.3f}, {given.y_m:.3f}, {given.yaw_rad:.4f})",
            )
        ran_with = result.goal_min_frames or FIRST_SIGHT  # older records went at first sight
        if ran_with != spec.goal_min_frames:
            raise ObjnavError(
                OrchestratorError.RESTORE_MISMATCH,
                f"{result.episode_key!r} ran with goal_min_frames {ran_with}, "
                f"this run with {spec.goal_min_frames} (--goal-min-frames)",
            )
        if result.max_steps is not None and result.max_steps != spec.max_steps:
            raise ObjnavError(
                OrchestratorError.RESTORE_MISMATCH,
                f"{result.episode_key!r} ran with max_steps {result.max_steps}, "
                f"this run with {spec.max_steps} (--max-steps)",
            )
        stopped_by = result.stop_rule or StopRule.PLANNER  # older records stopped where the planner did
        if stopped_by != spec.stop_rule:
            raise ObjnavError(
                OrchestratorError.RESTORE_MISMATCH,
                f"{result.episode_key!r} ran with stop rule {stopped_by.value}, "
                f"this run with {spec.stop_rule.value} (--stop-rule)",
            )
        checked.append(result)
    return checked


def _same_start(a: ScenePose, b: ScenePose) -> bool:
    return (
        abs(a.x_m - b.x_m) <= START_TOLERANCE_M
        and abs(a.y_m - b.y_m) <= START_TOLERANCE_M
        and abs(a.yaw_rad - b.yaw_rad) <= START_TOLERANCE_RAD
    )
