"""Where the planner would stop at the goal: the verified stop, carried out on the loop's state.

The rule itself is pure (:mod:`services.orchestrator.core.stop_check`); this module applies its
decision: it records it, and when a goal vanished on approach it asks the mapper to forget the
instance and sends the agent back to exploring.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from objnav.contracts.common import Action, Pose
from objnav.contracts.mapper import MapperError, ObjectInstance
from objnav.contracts.orchestrator import StopReason, StopRule
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from services.orchestrator.core.stop_check import (
    Decision,
    GoalCheck,
    Verdict,
    check_blocked_stop,
    check_stop,
)
from services.orchestrator.ports import MapperPort
from services.orchestrator.retry import Caller

if TYPE_CHECKING:
    from services.orchestrator.agent import LoopState, Trajectory


def at_goal(
    mapper: MapperPort,
    caller: Caller,
    geometry: MapGeometry,
    state: LoopState,
    trajectory: Trajectory,
    instance: ObjectInstance | None,
) -> Action | None:
    """The action where the planner would stop: ``stop`` once verified (or at once under the
    ``planner`` rule), a step towards verifying, or None when the goal was dropped and exploration
    goes on this step."""
    if state.spec.stop_rule == StopRule.PLANNER or instance is None:
        state.stop_reason = StopReason.PLANNER_STOP
        return Action.STOP
    decision = check_stop(
        state.goal_check,
        instance,
        state.localised,
        state.spec.goal,
        *_where(state, geometry),
        collided=state.step.collided,
    )
    record_check(trajectory, state, decision, instance)
    if decision.verdict == Verdict.STOP:
        state.stop_reason = StopReason.VERIFIED_GOAL
    if decision.verdict == Verdict.DROP:
        drop_goal(mapper, caller, state, instance)
    return decision.action


def at_blocked_goal(
    geometry: MapGeometry, state: LoopState, trajectory: Trajectory, instance: ObjectInstance
) -> Action | None:
    """Where the way closer to the goal instance is blocked within reach: ``stop`` at the instance
    re-detected within range, a turn towards it, or None (the planner's action stands). Only
    under the ``verified`` rule: without re-detection, a stop short of the goal is a guess."""
    if state.spec.stop_rule != StopRule.VERIFIED:
        return None
    decision = check_blocked_stop(
        state.goal_check, instance, state.localised, state.spec.goal, *_where(state, geometry)
    )
    if decision is None:
        return None
    record_check(trajectory, state, decision, instance, blocked=True)
    if decision.verdict == Verdict.STOP:
        state.stop_reason = StopReason.BLOCKED_GOAL
    return decision.action


def _where(state: LoopState, geometry: MapGeometry) -> tuple[Pose, float, tuple[int, int]]:
    """The pose and the map's frame, the last arguments of both stop checks."""
    return state.step.pose, geometry.cell_size_m, geometry.origin_cell


def record_check(
    trajectory: Trajectory,
    state: LoopState,
    decision: Decision,
    instance: ObjectInstance,
    blocked: bool = False,
) -> None:
    """One verification step in ``trajectory.goal_checks``, with the frame's detections of the goal
    category as the mapper localised them (what the decision read: confidence, cells, range)."""
    seen = [
        {
            "confidence": d.confidence,
            "cells": d.cells,
            "range_m": d.nearest_range_m,
            "xy_m": list(d.nearest_xy_m),
        }
        for d in state.localised
        if d.category == state.spec.goal
    ]
    trajectory.goal_checks.append(
        {
            "step": state.step.step,
            "verdict": decision.verdict.value,
            "action": decision.action.value if decision.action else None,
            "why": decision.why,
            "instance_cell": list(instance.nearest_cell),
            "blocked": blocked,
            "detections": seen,
        }
    )


def drop_goal(mapper: MapperPort, caller: Caller, state: LoopState, instance: ObjectInstance) -> None:
    """Forget a goal instance that vanished on approach, and go back to exploring."""
    try:
        caller("mapper", mapper.forget_object, state.episode_id, state.spec.goal, instance.nearest_cell)
    except ObjnavError as exc:
        if exc.code != MapperError.INSTANCE_NOT_FOUND:  # already gone: nothing to forget
            raise
    state.dropped_xy_m.append((instance.x_m, instance.y_m))
    state.goals_dropped += 1
    state.goal, state.goal_is_object, state.goal_check = None, False, GoalCheck()
    state.objects = caller("mapper", mapper.objects, state.episode_id, None, state.spec.goal)
