"""Robot sessions: one agent per robot, stepped with the robot's own frames and poses.

Each step stores the robot's frame (as the simulator stores its own), then calls the same
:class:`~services.orchestrator.agent.StepLogic` as ``objnav run``. Sessions live in this
orchestrator process (bounded: ``max_agents``, and idle ones expire after ``idle_s``); the
map, observations and detections live in Redis like any episode's.

A step refused for its input (index, pose, frame) changes nothing. A service that fails
before the mapper integrated the frame changes nothing either (the robot may send the step
again); one that fails after it marks the session failed, since its map then holds a frame
the agent has not acted on.
"""

from __future__ import annotations

import math
import secrets
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from objnav.contracts.agents import AgentError, AgentInfo, AgentRequest, AgentStepMeta, AgentStepResponse
from objnav.contracts.common import GOAL_CATEGORIES, Action, Detection, Pose
from objnav.contracts.mapper import (
    DetectionsResponse,
    ForgetObjectResponse,
    FrontiersResponse,
    ObjectsResponse,
    ObservationResponse,
)
from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, OrchestratorError
from objnav.contracts.sim import EpisodeStep
from objnav.errors import CommonError, ObjnavError
from objnav.layout_map import LayoutMap
from services.orchestrator.agent import AgentPorts, LoopState, StepLogic, Trajectory
from services.orchestrator.ports import DetectorPort, MapperPort, PlannerPort, ScorerPort
from services.orchestrator.retry import Caller, ServiceFailureError

ROBOT_SCENE = "robot"
PutFrame = Callable[[str, Mapping[str, npt.NDArray[np.generic]], Mapping[str, Any]], str]
"""(frame id, channels, meta) -> frame key: where a step's frame is stored."""
StepHook = Callable[[str, LoopState, Trajectory], None]
"""(agent id, state, trajectory), after every answered step (the viewer's live state)."""


@dataclass
class _Ports:
    mapper: MapperPort
    detector: DetectorPort
    scorer: ScorerPort
    planner: PlannerPort


class _IntegrateGuard:
    """The mapper, noting whether this step's frame went into the map (before that, a failed
    step leaves the map as it was)."""

    def __init__(self, mapper: MapperPort) -> None:
        self.mapper = mapper
        self.integrated = False

    def integrate(
        self, episode_id: str, frame_key: str, pose: Pose, *, collided: bool = False, teleport: bool = False
    ) -> ObservationResponse:
        response = self.mapper.integrate(episode_id, frame_key, pose, collided=collided, teleport=teleport)
        self.integrated = True
        return response

    def frontiers(
        self, episode_id: str, *, context: bool = False, goal: str | None = None, beyond_range: bool = False
    ) -> FrontiersResponse:
        return self.mapper.frontiers(episode_id, context=context, goal=goal, beyond_range=beyond_range)

    def add_detections(
        self, episode_id: str, frame_key: str, detections: Sequence[Detection]
    ) -> DetectionsResponse:
        return self.mapper.add_detections(episode_id, frame_key, detections)

    def objects(
        self, episode_id: str, category: str | None = None, outline_of: str | None = None
    ) -> ObjectsResponse:
        return self.mapper.objects(episode_id, category, outline_of)

    def forget_object(self, episode_id: str, category: str, cell: tuple[int, int]) -> ForgetObjectResponse:
        return self.mapper.forget_object(episode_id, category, cell)

    def layout_map(self, episode_id: str) -> LayoutMap:
        return self.mapper.layout_map(episode_id)


@dataclass
class AgentSession:
    agent_id: str
    request: AgentRequest
    logic: StepLogic
    guard: _IntegrateGuard
    last_used_s: float
    state: LoopState | None = None
    trajectory: Trajectory = field(default_factory=Trajectory)
    done: bool = False
    failed: str | None = None
    last: AgentStepResponse | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def next_step(self) -> int:
        return 0 if self.last is None else self.last.step + 1

    def info(self) -> AgentInfo:
        return AgentInfo(
            agent_id=self.agent_id,
            request=self.request,
            next_step=self.next_step,
            done=self.done,
            failed=self.failed,
        )

    def spec(self) -> EpisodeSpec:
        r = self.request
        return EpisodeSpec(
            scene=ROBOT_SCENE,
            goal=r.goal,
            policy=r.policy,
            detector=r.detector,
            seed=r.seed,
            max_steps=r.max_steps,
            goal_min_frames=r.goal_min_frames,
            stop_rule=r.stop_rule,
        )


def _not_found(agent_id: str) -> ObjnavError:
    return ObjnavError(
        AgentError.AGENT_NOT_FOUND,
        f"agent {agent_id!r} not found (never opened, closed, idle too long, or the orchestrator restarted)",
        agent_id=agent_id,
    )


class AgentSessions:
    """The robot sessions of one orchestrator process."""

    def __init__(
        self,
        ports_for: Callable[[DetectorKind], AgentPorts],
        max_agents: int,
        idle_s: float,
        clock: Callable[[], float] = time.monotonic,
        on_step: StepHook | None = None,
    ) -> None:
        self.ports_for = ports_for
        self.max_agents = max_agents
        self.idle_s = idle_s
        self.clock = clock
        self.on_step = on_step
        self._sessions: dict[str, AgentSession] = {}
        self._lock = threading.Lock()

    def open(self, request: AgentRequest) -> AgentInfo:
        if request.goal not in GOAL_CATEGORIES:
            raise ObjnavError(
                OrchestratorError.UNKNOWN_GOAL,
                f"unknown goal {request.goal!r}; expected one of {', '.join(GOAL_CATEGORIES)}",
                goal=request.goal,
            )
        ports = self.ports_for(request.detector)
        guard = _IntegrateGuard(ports.mapper)
        logic = StepLogic(_Ports(guard, ports.detector, ports.scorer, ports.planner), Caller())
        now = self.clock()
        with self._lock:
            for agent_id in [a for a, s in self._sessions.items() if now - s.last_used_s > self.idle_s]:
                self._sessions.pop(agent_id).logic.close()
            if len(self._sessions) >= self.max_agents:
                raise ObjnavError(
                    AgentError.TOO_MANY_AGENTS,
                    f"{self.max_agents} agent sessions are open; close one (DELETE /v1/agents/<id>) or wait",
                    max_agents=self.max_agents,
                )
            agent_id = f"agent-{secrets.token_hex(8)}"
            session = AgentSession(agent_id, request, logic, guard, now)
            self._sessions[agent_id] = session
        return session.info()

    def get(self, agent_id: str) -> AgentSession:
        with self._lock:
            session = self._sessions.get(agent_id)
        if session is None:
            raise _not_found(agent_id)
        return session

    def close(self, agent_id: str) -> None:
        with self._lock:
            session = self._sessions.pop(agent_id, None)
        if session is None:
            raise _not_found(agent_id)
        session.logic.close()

    def step(
        self,
        agent_id: str,
        meta: AgentStepMeta,
        arrays: Mapping[str, npt.NDArray[np.generic]],
        put_frame: PutFrame,
    ) -> AgentStepResponse:
        session = self.get(agent_id)
        if not session.lock.acquire(blocking=False):
            raise ObjnavError(
                AgentError.STEP_IN_PROGRESS, f"agent {agent_id}: another step is being processed"
            )
        try:
            session.last_used_s = self.clock()
            response = _step(session, meta, arrays, put_frame)
            if self.on_step is not None and session.state is not None:  # under the lock: a next step
                self.on_step(agent_id, session.state, session.trajectory)  # may not change what it reads
        finally:
            session.lock.release()
        return response


def _check_order(session: AgentSession, meta: AgentStepMeta) -> AgentStepResponse | None:
    """The answer already given, if this step repeats the last one; raises if out of order."""
    if session.last is not None and meta.step == session.last.step:
        return session.last  # the robot did not get the answer and sends the step again
    if session.failed is not None:
        raise ObjnavError(
            AgentError.AGENT_FAILED,
            f"agent {session.agent_id} failed: {session.failed}",
            reason=session.failed,
        )
    if session.done:
        raise ObjnavError(
            AgentError.AGENT_FINISHED,
            f"agent {session.agent_id} is done "
            f"(it answered stop or used its {session.request.max_steps} steps)",
        )
    if meta.step != session.next_step:
        raise ObjnavError(
            AgentError.STEP_OUT_OF_ORDER,
            f"agent {session.agent_id} expects step {session.next_step}, got {meta.step}",
            expected=session.next_step,
            got=meta.step,
        )
    return None


def _step(
    session: AgentSession,
    meta: AgentStepMeta,
    arrays: Mapping[str, npt.NDArray[np.generic]],
    put_frame: PutFrame,
) -> AgentStepResponse:
    repeated = _check_order(session, meta)
    if repeated is not None:
        return repeated
    started = time.perf_counter()
    request = session.request
    frame_meta: dict[str, Any] = {
        "episode_id": session.agent_id,
        "step": meta.step,
        "pose": meta.pose.model_dump(),
        "camera": request.camera.model_dump(),
    }
    if meta.instance_categories is not None:
        frame_meta["instance_categories"] = meta.instance_categories
    frame_key = put_frame(f"{session.agent_id}-{meta.step}", arrays, frame_meta)
    observation = EpisodeStep(
        episode_id=session.agent_id,
        scene=ROBOT_SCENE,
        goal=request.goal,
        step=meta.step,
        action=Action(session.trajectory.actions[-1]) if session.trajectory.actions else None,
        pose=meta.pose,
        collided=meta.collided,
        frame_key=frame_key,
        camera=request.camera,
    )
    state = session.state
    previous = state.step if state is not None else None
    if state is None:
        state = LoopState(session.spec(), session.agent_id, observation, np.random.default_rng(request.seed))
    else:
        state.step = observation
    decisions_before = len(session.trajectory.decisions)
    session.guard.integrated = False
    try:
        action = session.logic.step(state, session.trajectory, teleport=meta.step == 0)
    except (ObjnavError, ServiceFailureError) as exc:
        _failed(session, state, previous, exc)
        raise
    if previous is not None:
        state.distance_m += math.hypot(meta.pose.x_m - previous.pose.x_m, meta.pose.y_m - previous.pose.y_m)
    session.state = state
    session.trajectory.actions.append(action.value)
    session.done = action == Action.STOP or meta.step + 1 >= request.max_steps
    decisions = session.trajectory.decisions
    response = AgentStepResponse(
        agent_id=session.agent_id,
        step=meta.step,
        action=action,
        done=session.done,
        current_goal=state.goal,
        goal_seen=state.goal_is_object,
        goal_seen_at_step=state.goal_seen_at,
        chosen_frontier=None if state.goal_is_object else state.goal_frontier_id,
        decision=decisions[-1] if len(decisions) > decisions_before else None,
        detections=len(state.detections.get(frame_key, [])),
        frame_key=frame_key,
        step_ms=round((time.perf_counter() - started) * 1000.0, 3),
    )
    session.last = response
    return response


def _failed(
    session: AgentSession,
    state: LoopState,
    previous: EpisodeStep | None,
    exc: ObjnavError | ServiceFailureError,
) -> None:
    """Undo nothing if the map never saw the frame; otherwise the session is failed."""
    if session.guard.integrated:
        session.failed = str(exc) if isinstance(exc, ServiceFailureError) else f"{exc.code}: {exc.message}"
        session.state = state
    elif previous is not None:
        state.step = previous
    if isinstance(exc, ServiceFailureError):
        raise ObjnavError(CommonError.UPSTREAM_UNAVAILABLE, str(exc), agent_failed=session.failed is not None)
