"""The episode loop: act -> integrate -> detect -> localise -> choose -> plan, every step.

It talks to the services only through :class:`~services.orchestrator.ports.Ports`, so
the same loop runs over HTTP or in process. Every decision (frontiers offered, their
descriptions and scores, the choice and the rule that made it) is recorded.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from statistics import median
from typing import Any

import numpy as np

from objnav.contracts.common import Action, Detection, Pose
from objnav.contracts.mapper import ObjectsResponse
from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec, Policy
from objnav.contracts.planner import Goal, GoalKind, PlanRequest, PlanResponse, PlanStatus
from objnav.contracts.scorer import ScoreDescriptionsRequest, ScoreResponse
from objnav.contracts.sim import EpisodeStep
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from services.orchestrator.core.goals import confirmed_goal
from services.orchestrator.policies import PolicyContext, choose_frontier, random_action, random_point_goal
from services.orchestrator.ports import Ports
from services.orchestrator.retry import Caller, ServiceFailureError

NUM_LOCAL_STEPS = 10
"""Thesis: choose a new long-term goal every 10 steps (or when reached or unreachable)."""
MAX_REPLANS_PER_STEP = 3
FALLBACK_ACTION = Action.TURN_LEFT
"""When no goal can be planned this step, turning in place reveals more of the map."""
UNREACHABLE_COOLDOWN_STEPS = 2 * NUM_LOCAL_STEPS
"""A frontier the planner found unreachable is not offered again for this many steps. Without it
the best frontier was chosen again at every replan: in Gibson's Cosmos an agent spent 336 of its
500 steps turning in place, each step paying three whole-map plans to the same frontier."""


@dataclass
class Trajectory:
    poses: list[dict[str, float]] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    collided: list[bool] = field(default_factory=list)
    frame_keys: list[str] = field(default_factory=list)
    goals: list[dict[str, Any] | None] = field(default_factory=list)
    decisions: list[dict[str, Any]] = field(default_factory=list)
    detections: dict[str, list[dict[str, Any]]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "poses": self.poses,
            "actions": self.actions,
            "collided": self.collided,
            "frame_keys": self.frame_keys,
            "goals": self.goals,
            "decisions": self.decisions,
            "detections": self.detections,
        }


@dataclass
class LoopState:
    spec: EpisodeSpec
    episode_id: str
    step: EpisodeStep
    rng: np.random.Generator
    goal: Goal | None = None
    goal_is_object: bool = False
    steps_on_goal: int = 0
    goal_seen_at: int | None = None
    objects: ObjectsResponse | None = None
    detections: dict[str, list[Detection]] = field(default_factory=dict)
    frames: list[str] = field(default_factory=list)
    distance_m: float = 0.0
    goal_frontier_id: str | None = None
    unreachable_until: dict[str, int] = field(default_factory=dict)
    """Frontier id -> the step from which it may be chosen again."""


StepHook = Callable[[LoopState, Trajectory], None]


class EpisodeRunner:
    def __init__(
        self,
        ports: Ports,
        caller: Caller | None = None,
        num_local_steps: int = NUM_LOCAL_STEPS,
        on_step: StepHook | None = None,
        geometry: MapGeometry | None = None,
    ) -> None:
        self.ports = ports
        self.caller = caller or Caller()
        self.num_local_steps = num_local_steps
        self.on_step = on_step
        self.geometry = geometry or MapGeometry()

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
            self._observe(state, trajectory, teleport=True)
            while not state.step.done and state.step.step < spec.max_steps:
                tick = time.perf_counter()
                action = self._decide(state, trajectory)
                previous = state.step.pose
                # the step id makes a retry after a lost reply idempotent (the sim answers the same)
                state.step = self.caller("sim", self.ports.sim.act, state.episode_id, action, state.step.step)
                state.distance_m += math.hypot(
                    state.step.pose.x_m - previous.x_m, state.step.pose.y_m - previous.y_m
                )
                trajectory.actions.append(action.value)
                if action == Action.STOP:  # nothing left to map: record where the agent stopped
                    self._record_pose(state, trajectory)
                else:
                    self._observe(state, trajectory, teleport=False)
                step_times_ms.append((time.perf_counter() - tick) * 1000.0)
                if self.on_step:
                    self.on_step(state, trajectory)
        except ServiceFailureError as exc:
            failure = str(exc)
        except ObjnavError as exc:  # a service refused a request mid-episode: a bug, reported as such
            failure = f"{exc.code}: {exc.message}"
        return self._result(state, trajectory, failure, started, step_times_ms), trajectory

    # -- one step ------------------------------------------------------------------
    def _observe(self, state: LoopState, trajectory: Trajectory, teleport: bool) -> None:
        step = state.step
        integrate = self.ports.mapper.integrate
        self.caller(
            "mapper",
            lambda: integrate(
                state.episode_id, step.frame_key, step.pose, collided=step.collided, teleport=teleport
            ),
        )
        detected = self.caller("detector", self.ports.detector.detect, step.frame_key)
        state.detections[step.frame_key] = list(detected.detections)
        state.frames.append(step.frame_key)
        if detected.detections:
            self.caller(
                "mapper",
                self.ports.mapper.add_detections,
                state.episode_id,
                step.frame_key,
                detected.detections,
            )
            trajectory.detections[step.frame_key] = [d.model_dump() for d in detected.detections]
        if any(d.category == state.spec.goal for d in detected.detections) or state.goal_is_object:
            state.objects = self.caller("mapper", self.ports.mapper.objects, state.episode_id)
        self._record_pose(state, trajectory)

    @staticmethod
    def _record_pose(state: LoopState, trajectory: Trajectory) -> None:
        trajectory.poses.append(state.step.pose.model_dump())
        trajectory.collided.append(state.step.collided)
        trajectory.frame_keys.append(state.step.frame_key)

    def _decide(self, state: LoopState, trajectory: Trajectory) -> Action:
        spec = state.spec
        instance = confirmed_goal(state.objects, spec.goal, spec.goal_min_frames) if state.objects else None
        if instance is not None:
            if state.goal_seen_at is None:
                state.goal_seen_at = state.step.step
            state.goal = Goal(kind=GoalKind.OBJECT, cells=[instance.nearest_cell])
            state.goal_is_object = True
        elif state.spec.policy == Policy.RANDOM_WALK:
            trajectory.goals.append(None)
            return random_action(state.rng)
        for attempt in range(MAX_REPLANS_PER_STEP):
            if state.goal is None or (
                not state.goal_is_object and state.steps_on_goal >= self.num_local_steps
            ):
                self._choose(state, trajectory)
            assert state.goal is not None
            plan = self._plan(state, collided=state.step.collided and attempt == 0)
            state.steps_on_goal += 1
            if plan.action is not None and (plan.status == PlanStatus.MOVING or plan.action == Action.STOP):
                trajectory.goals.append(state.goal.model_dump(mode="json"))
                return plan.action
            # Reached a frontier or point, or the goal is unreachable: choose again.
            if plan.status == PlanStatus.UNREACHABLE and not state.goal_is_object and state.goal_frontier_id:
                state.unreachable_until[state.goal_frontier_id] = state.step.step + UNREACHABLE_COOLDOWN_STEPS
            state.goal = None
            state.goal_is_object = False
            state.objects = None if plan.status == PlanStatus.UNREACHABLE else state.objects
        trajectory.goals.append(None)
        return FALLBACK_ACTION

    def _plan(self, state: LoopState, collided: bool) -> PlanResponse:
        # The collision is reported once per step, not once per replan within the step.
        assert state.goal is not None
        request = PlanRequest(
            episode_id=state.episode_id,
            pose=state.step.pose,
            goal=state.goal,
            collided=collided,
            step=state.step.step,
        )
        plan: PlanResponse = self.caller("planner", self.ports.planner.plan, request)
        return plan

    def _choose(self, state: LoopState, trajectory: Trajectory) -> None:
        state.steps_on_goal = 0
        state.goal_frontier_id = None
        policy = state.spec.policy
        ctx = self._context(state)
        if policy in (Policy.RANDOM_MAP_SAMPLE, Policy.RANDOM_WALK):
            state.goal = random_point_goal(ctx)
            trajectory.decisions.append(
                {"step": state.step.step, "rule": "random sample", "goal": state.goal.cells}
            )
            return
        offered = self.caller("mapper", self.ports.mapper.frontiers, state.episode_id).frontiers
        now = state.step.step
        frontiers = [f for f in offered if state.unreachable_until.get(f.id, now) <= now]
        excluded = sorted({f.id for f in offered} - {f.id for f in frontiers})
        if not frontiers:
            state.goal = random_point_goal(ctx)
            rule = "every frontier unreachable: random sample" if offered else "no frontier: random sample"
            trajectory.decisions.append(
                {"step": now, "rule": rule, "goal": state.goal.cells, "excluded": excluded}
            )
            return
        choice = choose_frontier(policy, ctx, frontiers)
        state.goal = choice.goal
        state.goal_frontier_id = str(choice.record["chosen"])
        record = {"step": now, **choice.record}
        if excluded:
            record["excluded"] = excluded
        trajectory.decisions.append(record)

    def _context(self, state: LoopState) -> PolicyContext:
        def score(request: ScoreDescriptionsRequest) -> ScoreResponse:
            response: ScoreResponse = self.caller("scorer", self.ports.scorer.score_descriptions, request)
            return response

        def objects() -> ObjectsResponse:
            response: ObjectsResponse = self.caller("mapper", self.ports.mapper.objects, state.episode_id)
            return response

        return PolicyContext(
            goal_category=state.spec.goal,
            step=state.step.step,
            agent_cell=self._cell(state.step.pose),
            rng=state.rng,
            frames=state.frames,
            detections=state.detections,
            score=score,
            objects=objects,
            geometry=self.geometry,
        )

    def _cell(self, pose: Pose) -> tuple[int, int]:
        return self.geometry.cell_of(pose.x_m, pose.y_m)

    # -- the record ------------------------------------------------------------------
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
        return EpisodeResult(
            episode_key=spec.episode_key,
            episode_id=state.episode_id,
            scene=spec.scene,
            goal=spec.goal,
            episode_index=spec.episode_index,
            policy=spec.policy,
            detector=spec.detector,
            success=bool(metrics and metrics.success),
            spl=metrics.spl if metrics else 0.0,
            dtg_m=metrics.distance_to_goal_m if metrics else float("nan"),
            steps=metrics.steps if metrics else state.step.step,
            path_length_m=metrics.path_length_m if metrics else state.distance_m,
            geodesic_start_m=metrics.geodesic_start_m if metrics else float("nan"),
            collisions=metrics.collisions if metrics else 0,
            goal_seen_at_step=state.goal_seen_at,
            decisions=len(trajectory.decisions),
            failure_reason=failure,
            wall_time_s=round(time.perf_counter() - started, 3),
            step_time_ms_median=round(median(step_ms), 3) if step_ms else 0.0,
            timings_ms=self.caller.medians_ms(),
            protocol=metrics.protocol if metrics else "unknown",
            start_scene=metrics.start_scene if metrics else spec.start_scene,
            file_episode_id=spec.file_episode_id,
            goal_min_frames=spec.goal_min_frames,
            max_steps=spec.max_steps,
        )
