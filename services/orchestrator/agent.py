"""One step of the agent: integrate -> detect -> localise -> choose -> plan, whatever the frame source.

:class:`StepLogic` is the per-step logic of an episode. The simulator loop
(:class:`~services.orchestrator.episode.EpisodeRunner`) and the robot step API
(``POST /v1/agents/{id}/steps``, :mod:`services.orchestrator.agents`) both call it: the
loop with the frames the sim renders, the API with the frames a robot sends. It talks to
the mapper, detector, scorer and planner only through their ports, never to the sim.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from objnav.contracts.common import Action, Detection, Pose
from objnav.contracts.mapper import DetectionsResponse, LocalisedDetection, ObjectsResponse
from objnav.contracts.orchestrator import EpisodeSpec, Policy, StopReason
from objnav.contracts.planner import Goal, GoalKind, PlanRequest, PlanResponse, PlanStatus
from objnav.contracts.scorer import ScoreDescriptionsRequest, ScoreResponse
from objnav.contracts.sim import EpisodeStep
from objnav.geometry import MapGeometry
from services.orchestrator.core.frontier_memory import FrontierMemory
from services.orchestrator.core.goals import confirmed_goal, goal_cells
from services.orchestrator.core.stop_check import GoalCheck, blocked_near
from services.orchestrator.core.value import ScoreCache
from services.orchestrator.policies import (
    VALUE_POLICIES,
    PolicyContext,
    choose_frontier,
    frontier_goal,
    offered_rows,
    random_action,
    random_point_goal,
    score_words_with,
)
from services.orchestrator.ports import DetectorPort, MapperPort, PlannerPort, ScorerPort
from services.orchestrator.retry import Caller
from services.orchestrator.stopping import at_blocked_goal, at_goal

NUM_LOCAL_STEPS = 10
"""Thesis: choose a new long-term goal every 10 steps (or when reached or unreachable)."""
MAX_REPLANS_PER_STEP = 3
FALLBACK_ACTION = Action.TURN_LEFT
"""When no goal can be planned this step, turning in place reveals more of the map."""
UNREACHABLE_COOLDOWN_STEPS = 2 * NUM_LOCAL_STEPS
"""A frontier the planner found unreachable is not offered again for this many steps. Without it
the best frontier was chosen again at every replan: in Gibson's Cosmos an agent spent 336 of its
500 steps turning in place, each step paying three whole-map plans to the same frontier. It
doubles each time the same place is found unreachable again (``FrontierMemory.unreachable``)."""


@dataclass
class Trajectory:
    poses: list[dict[str, float]] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    collided: list[bool] = field(default_factory=list)
    frame_keys: list[str] = field(default_factory=list)
    goals: list[dict[str, Any] | None] = field(default_factory=list)
    decisions: list[dict[str, Any]] = field(default_factory=list)
    detections: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    goal_checks: list[dict[str, Any]] = field(default_factory=list)
    """Each step of a stop's verification: verdict, action and why (services/.../stop_check.py)."""

    def to_json(self) -> dict[str, Any]:
        return {
            "goal_checks": self.goal_checks,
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
    """The latest observation: its step index, pose, collision flag and frame key."""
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
    frontier_memory: FrontierMemory = field(default_factory=FrontierMemory)
    """Frontiers reached (never offered again) or found unreachable (left alone for a while)."""
    score_cache: ScoreCache | None = None
    """llm-value: goal probabilities of the object lists already scored this episode."""
    localised: list[LocalisedDetection] = field(default_factory=list)
    """Where the current frame's detections landed on the map (the mapper's answer)."""
    goal_check: GoalCheck = field(default_factory=GoalCheck)
    dropped_xy_m: list[tuple[float, float]] = field(default_factory=list)
    """Centres of the goal instances dropped this episode (never gone to again)."""
    goals_dropped: int = 0
    stop_reason: StopReason | None = None


class AgentPorts(Protocol):
    """The services one step needs (``Ports`` has them, plus the sim)."""

    @property
    def mapper(self) -> MapperPort: ...
    @property
    def detector(self) -> DetectorPort: ...
    @property
    def scorer(self) -> ScorerPort: ...
    @property
    def planner(self) -> PlannerPort: ...


class StepLogic:
    """Observe a frame, then decide the next action: the same code for every frame source."""

    def __init__(
        self,
        ports: AgentPorts,
        caller: Caller,
        num_local_steps: int = NUM_LOCAL_STEPS,
        geometry: MapGeometry | None = None,
        pipeline: bool = True,
        defer_detections: bool = False,
        beyond_range: bool = True,
    ) -> None:
        """``pipeline``: overlap each step's detection with the mapper's integration (False: one
        call after another, the reference the test of unchanged actions compares against).

        ``defer_detections`` (with ``pipeline``): a frame's detections that cannot change this
        step's decision (no goal-category detection, no goal instance being approached) go to the
        mapper in the background, while the planner plans and the sim renders the next frame; any
        call that reads the mapper's objects waits for them first (:meth:`settle`). The sim loop
        defers; the robot API does not, so a failed call fails the step that made it."""
        self.ports = ports
        self.caller = caller
        self.num_local_steps = num_local_steps
        self.geometry = geometry or MapGeometry()
        self.pipeline = pipeline
        self.defer_detections = defer_detections and pipeline
        self.beyond_range = beyond_range
        self._executor: ThreadPoolExecutor | None = None
        self._pending: tuple[LoopState, Future[DetectionsResponse]] | None = None

    def _pool(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="episode-detect")
        return self._executor

    def settle(self) -> None:
        """Wait for the detections sent in the background; re-raise the mapper's error, if any."""
        if self._pending is None:
            return
        state, landed = self._pending
        self._pending = None
        state.localised = list(landed.result().localised)

    def close(self) -> None:
        """Wait for a background call (its error is dropped: the episode is over), then stop the
        pipeline's thread (an idle logic keeps none; the next step starts it again)."""
        if self._pending is not None:
            self._pending[1].exception()
            self._pending = None
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    def step(self, state: LoopState, trajectory: Trajectory, teleport: bool) -> Action:
        """Observe ``state.step`` (its frame and pose), then decide: the robot API's one call."""
        self.observe(state, trajectory, teleport=teleport)
        return self.decide(state, trajectory)

    def observe(self, state: LoopState, trajectory: Trajectory, teleport: bool) -> None:
        self.settle()  # the last frame's detections land before this frame's
        step = state.step
        integrate = self.ports.mapper.integrate

        def integrate_frame() -> None:
            self.caller(
                "mapper",
                lambda: integrate(
                    state.episode_id, step.frame_key, step.pose, collided=step.collided, teleport=teleport
                ),
            )

        # Detection reads only the frame's RGB, integration only its depth and pose: they overlap
        # (the detector and the mapper each use a core). Whatever they return is used in the
        # order the sequential loop used it, so the episode's actions do not change.
        if self.pipeline:
            detect = self.ports.detector.detect
            detecting = self._pool().submit(self.caller, "detector", detect, step.frame_key)
            try:
                integrate_frame()
            finally:
                detected = detecting.result()  # re-raises the detector's error; never left running
        else:
            integrate_frame()
            detected = self.caller("detector", self.ports.detector.detect, step.frame_key)
        state.detections[step.frame_key] = list(detected.detections)
        state.frames.append(step.frame_key)
        state.localised = []
        goal_relevant = (
            any(d.category == state.spec.goal for d in detected.detections) or state.goal_is_object
        )
        if detected.detections:
            mapper, detections = self.ports.mapper, detected.detections

            def add() -> DetectionsResponse:
                return mapper.add_detections(state.episode_id, step.frame_key, detections)

            if self.defer_detections and not goal_relevant:
                self._pending = (state, self._pool().submit(self.caller, "mapper", add))
            else:
                state.localised = list(self.caller("mapper", add).localised)
            # masks stay out of the record (kilobytes per frame): the boxes are what people look at
            trajectory.detections[step.frame_key] = [
                d.model_dump(exclude={"mask"}) for d in detected.detections
            ]
        if goal_relevant:
            state.objects = self.caller(
                "mapper", self.ports.mapper.objects, state.episode_id, None, state.spec.goal
            )
        self.record_pose(state, trajectory)

    @staticmethod
    def record_pose(state: LoopState, trajectory: Trajectory) -> None:
        trajectory.poses.append(state.step.pose.model_dump())
        trajectory.collided.append(state.step.collided)
        trajectory.frame_keys.append(state.step.frame_key)

    def decide(self, state: LoopState, trajectory: Trajectory) -> Action:
        spec = state.spec
        instance = (
            confirmed_goal(state.objects, spec.goal, spec.goal_min_frames, state.dropped_xy_m)
            if state.objects
            else None
        )
        if instance is not None:
            if state.goal_seen_at is None:
                state.goal_seen_at = state.step.step
            # its outline: the planner goes to the object's nearest reachable side, wherever the agent is
            state.goal = Goal(kind=GoalKind.OBJECT, cells=goal_cells(instance))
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
            if (
                plan.action != Action.STOP
                and state.goal_is_object
                and instance is not None
                and blocked_near(instance, plan.status, state.step.collided)
            ):
                self.settle()
                action = at_blocked_goal(self.geometry, state, trajectory, instance)
                if action is not None:
                    trajectory.goals.append(state.goal.model_dump(mode="json"))
                    return action
            if plan.action == Action.STOP:
                self.settle()
                action = at_goal(self.ports.mapper, self.caller, self.geometry, state, trajectory, instance)
                if action is not None:
                    goal = state.goal.model_dump(mode="json") if state.goal is not None else None
                    trajectory.goals.append(goal)
                    return action
                instance = None  # the goal was dropped: choose a frontier now
                continue
            if plan.action is not None and plan.status == PlanStatus.MOVING:
                trajectory.goals.append(state.goal.model_dump(mode="json"))
                return plan.action
            # Reached a frontier or point, or the goal is unreachable: choose again.
            if not state.goal_is_object and state.goal_frontier_id and state.goal.cells:
                cell = state.goal.cells[0]
                if plan.status == PlanStatus.UNREACHABLE:
                    state.frontier_memory.unreachable(cell, state.step.step, UNREACHABLE_COOLDOWN_STEPS)
                elif plan.status == PlanStatus.REACHED:
                    state.frontier_memory.reached(cell)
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
        self.settle()  # frontiers and their context read the objects the mapper holds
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
        if policy in VALUE_POLICIES:
            mapper = self.ports.mapper
            response = self.caller(
                "mapper", lambda: mapper.frontiers(state.episode_id, context=True, goal=state.spec.goal)
            )
            ctx.regions = {region.id: region for region in response.regions}
            if state.score_cache is None:
                state.score_cache = ScoreCache(score_words_with(ctx))
            ctx.score_cache = state.score_cache
        else:
            response = self.caller("mapper", self.ports.mapper.frontiers, state.episode_id)
        offered = response.frontiers
        now = state.step.step
        frontiers, left_out = state.frontier_memory.split(offered, now)
        excluded = sorted(left_out)
        if not frontiers and self._beyond_range(state, trajectory, excluded):
            return
        if not frontiers:
            state.goal = random_point_goal(ctx)
            rule = "no frontier: random sample"
            if offered:
                rule = "every frontier reached or unreachable: random sample"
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
            record["excluded_why"] = left_out
        trajectory.decisions.append(record)

    def _beyond_range(self, state: LoopState, trajectory: Trajectory, excluded: list[str]) -> bool:
        """No frontier in range is left: go to the nearest one beyond it, if the window has one.

        The thesis samples a random point then; on large Gibson houses that left whole wings
        unexplored once the rooms near the agent were done (docs/orchestrator.md)."""
        if not self.beyond_range:
            return False
        mapper, now = self.ports.mapper, state.step.step
        far = self.caller("mapper", lambda: mapper.frontiers(state.episode_id, beyond_range=True))
        kept, left_out = state.frontier_memory.split(far.frontiers, now)
        if not kept:
            return False
        nearest = kept[0]
        state.goal = frontier_goal(nearest)
        state.goal_frontier_id = nearest.id
        record: dict[str, Any] = {
            "step": now,
            "rule": "no frontier in range: nearest beyond range",
            "frontiers": offered_rows(kept),
            "chosen": nearest.id,
        }
        if excluded or left_out:
            record["excluded"] = sorted({*excluded, *left_out})
        trajectory.decisions.append(record)
        return True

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
