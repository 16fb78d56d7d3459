"""The episode loop: act -> integrate -> detect -> localise -> choose -> plan, every step.

The loop steps the simulator; everything after ``act`` is :class:`~services.orchestrator.agent.StepLogic`,
which the robot step API calls too. It talks to the services only through
:class:`~services.orchestrator.ports.Ports`, so the same loop runs over HTTP or in process.
Every decision (frontiers offered, their descriptions and scores, the choice and the rule
that made it) is recorded.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from statistics import median

import numpy as np

from objnav.contracts.common import Action
from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec, StopReason
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from services.orchestrator.agent import (
    NUM_LOCAL_STEPS,
    UNREACHABLE_COOLDOWN_STEPS,
    LoopState,
    StepLogic,
    Trajectory,
)
from services.orchestrator.core.results import EpisodeProgress, episode_result
from services.orchestrator.ports import Ports
from services.orchestrator.retry import Caller, ServiceFailureError

__all__ = ["UNREACHABLE_COOLDOWN_STEPS", "EpisodeRunner", "LoopState", "StepHook", "Trajectory"]

StepHook = Callable[[LoopState, Trajectory], None]


class EpisodeRunner:
    def __init__(
        self,
        ports: Ports,
        caller: Caller | None = None,
        num_local_steps: int = NUM_LOCAL_STEPS,
        on_step: StepHook | None = None,
        geometry: MapGeometry | None = None,
        pipeline: bool = True,
    ) -> None:
        """``pipeline``: overlap each step's detection with the mapper's integration
        (:class:`~services.orchestrator.agent.StepLogic`)."""
        self.ports = ports
        self.caller = caller or Caller()
        self.num_local_steps = num_local_steps
        self.on_step = on_step
        self.geometry = geometry or MapGeometry()
        self.logic = StepLogic(
            ports, self.caller, num_local_steps, self.geometry, pipeline, defer_detections=pipeline
        )

    def run(self, spec: EpisodeSpec) -> tuple[EpisodeResult, Trajectory]:
        """Run one episode. Bad specs raise ``ObjnavError`` before any step is taken."""
        started = time.perf_counter()
        self.caller.timings_ms.clear()
        trajectory = Trajectory()
        # No retry here: a bad scene or goal is the caller's error, raised before any step.
        first = self.ports.sim.create_episode(
            spec.scene, spec.goal, spec.episode_index, start_scene=spec.start_scene
        )
        state = LoopState(spec, first.episode_id, first, np.random.default_rng(spec.seed))
        step_times_ms: list[float] = []
        failure: str | None = None
        try:
            self.logic.observe(state, trajectory, teleport=True)
            while not state.step.done and state.step.step < spec.max_steps:
                tick = time.perf_counter()
                action = self.logic.decide(state, trajectory)
                previous = state.step.pose
                # the step id makes a retry after a lost reply idempotent (the sim answers the same)
                state.step = self.caller("sim", self.ports.sim.act, state.episode_id, action, state.step.step)
                state.distance_m += math.hypot(
                    state.step.pose.x_m - previous.x_m, state.step.pose.y_m - previous.y_m
                )
                trajectory.actions.append(action.value)
                if action == Action.STOP:  # nothing left to map: record where the agent stopped
                    self.logic.record_pose(state, trajectory)
                else:
                    self.logic.observe(state, trajectory, teleport=False)
                step_times_ms.append((time.perf_counter() - tick) * 1000.0)
                if self.on_step:
                    self.on_step(state, trajectory)
            self.logic.settle()  # the last frame's detections are in the map before it is read
        except ServiceFailureError as exc:
            failure = str(exc)
        except ObjnavError as exc:  # a service refused a request mid-episode: a bug, reported as such
            failure = f"{exc.code}: {exc.message}"
        finally:
            self.logic.close()
        return self._result(state, trajectory, failure, started, step_times_ms), trajectory

    # -- the record ------------------------------------------------------------------
    @staticmethod
    def _stop_reason(state: LoopState, trajectory: Trajectory) -> StopReason:
        if trajectory.actions and trajectory.actions[-1] == Action.STOP.value:
            return state.stop_reason or StopReason.PLANNER_STOP
        return StopReason.MAX_STEPS  # the loop's limit, or the sim's own (done without a stop)

    def _result(
        self,
        state: LoopState,
        trajectory: Trajectory,
        failure: str | None,
        started: float,
        step_ms: list[float],
    ) -> EpisodeResult:
        spec = state.spec
        try:
            metrics = self.caller("sim", self.ports.sim.metrics, state.episode_id)
        except (ServiceFailureError, ObjnavError) as exc:
            failure = failure or f"metrics unavailable: {exc}"
            metrics = None
        progress = EpisodeProgress(
            episode_id=state.episode_id,
            steps=state.step.step,
            distance_m=state.distance_m,
            goal_seen_at_step=state.goal_seen_at,
            decisions=len(trajectory.decisions),
            wall_time_s=round(time.perf_counter() - started, 3),
            step_time_ms_median=round(median(step_ms), 3) if step_ms else 0.0,
            timings_ms=self.caller.medians_ms(),
            stop_reason=self._stop_reason(state, trajectory),
            goals_dropped=state.goals_dropped,
        )
        return episode_result(spec, metrics, progress, failure)
