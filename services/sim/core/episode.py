"""Episodes: deterministic starts, the action loop's bookkeeping, and Habitat's metrics."""

from __future__ import annotations

import hashlib
import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from objnav.contracts.common import MAX_EPISODE_STEPS, Action
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from objnav.grids import Float64Grid
from services.sim.core.agent import AgentState, act
from services.sim.core.geodesic import distance_at
from services.sim.core.navgrid import NavGrid

SUCCESS_DISTANCE_M = 0.1
MIN_START_DISTANCE_M = 3.0
MAX_START_DISTANCE_M = 30.0


@dataclass(frozen=True)
class EpisodeState:
    """Everything needed to continue an episode on any replica (stored as JSON in Redis)."""

    episode_id: str
    scene_id: str
    goal: str
    episode_index: int
    start: AgentState
    agent: AgentState
    geodesic_start_m: float
    step: int = 0
    path_length_m: float = 0.0
    collisions: int = 0
    done: bool = False
    stopped: bool = False
    path_xy: tuple[tuple[float, float], ...] = field(default_factory=tuple)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeState:
        values = dict(data)
        values["start"] = AgentState(**values["start"])
        values["agent"] = AgentState(**values["agent"])
        values["path_xy"] = tuple(tuple(p) for p in values["path_xy"])
        return cls(**values)


def stable_seed(*parts: str | int) -> list[int]:
    """A seed sequence from strings and ints, the same in every process (no ``hash()``)."""
    digest = hashlib.sha256("\x1f".join(str(p) for p in parts).encode()).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]


def sample_start(
    nav: NavGrid,
    field_m: Float64Grid,
    scene_id: str,
    goal: str,
    index: int,
    min_m: float = MIN_START_DISTANCE_M,
    max_m: float = MAX_START_DISTANCE_M,
) -> AgentState:
    """A navigable start ``min_m``..``max_m`` geodesic metres from the goal's view points."""
    ok = nav.navigable & (field_m >= min_m) & (field_m <= max_m)
    cells = np.flatnonzero(ok)
    if cells.size == 0:
        raise ObjnavError(
            SimError.NO_VALID_START,
            f"no navigable start {min_m}-{max_m} m from a view point of {goal!r} in {scene_id}",
            scene=scene_id,
            goal=goal,
        )
    rng = np.random.default_rng(stable_seed(scene_id, goal, index))
    row, col = np.unravel_index(int(cells[int(rng.integers(cells.size))]), nav.frame.shape)
    x, y = nav.frame.xy_of(int(row), int(col))
    return AgentState(x, y, float(rng.uniform(-math.pi, math.pi)), 0.0)


def new_episode(
    episode_id: str,
    scene_id: str,
    goal: str,
    index: int,
    nav: NavGrid,
    field_m: Float64Grid,
    min_m: float = MIN_START_DISTANCE_M,
    max_m: float = MAX_START_DISTANCE_M,
) -> EpisodeState:
    """Episode ``index`` of (scene, goal): its deterministic start and shortest path length."""
    start = sample_start(nav, field_m, scene_id, goal, index, min_m, max_m)
    shortest = distance_at(field_m, nav.frame, start.x_m, start.y_m)
    return EpisodeState(
        episode_id, scene_id, goal, index, start, start, shortest, path_xy=((start.x_m, start.y_m),)
    )


def advance(
    state: EpisodeState, action: Action, nav: NavGrid, max_steps: int = MAX_EPISODE_STEPS
) -> tuple[EpisodeState, bool]:
    """One action: the new state and whether it collided. Acting after the end is an error."""
    if state.done:
        raise ObjnavError(
            SimError.EPISODE_DONE,
            f"episode {state.episode_id} has ended",
            episode_id=state.episode_id,
            steps=state.step,
        )
    step = state.step + 1
    if action == Action.STOP:
        return replace(state, step=step, done=True, stopped=True), False
    agent, collided = act(nav, state.agent, action)
    moved = math.hypot(agent.x_m - state.agent.x_m, agent.y_m - state.agent.y_m)
    path = (*state.path_xy, (agent.x_m, agent.y_m)) if moved > 0 else state.path_xy
    return replace(
        state,
        agent=agent,
        step=step,
        path_length_m=state.path_length_m + moved,
        collisions=state.collisions + int(collided),
        done=step >= max_steps,
        path_xy=path,
    ), collided


@dataclass(frozen=True)
class Metrics:
    distance_to_goal_m: float
    success: bool
    spl: float


def spl(success: bool, shortest_m: float, path_m: float) -> float:
    """Habitat's SPL term of one episode: S * l / max(p, l)."""
    if not success:
        return 0.0
    if shortest_m <= 0.0:
        return 1.0
    return shortest_m / max(path_m, shortest_m)


def metrics(state: EpisodeState, field_m: Float64Grid, nav: NavGrid) -> Metrics:
    dtg = distance_at(field_m, nav.frame, state.agent.x_m, state.agent.y_m)
    success = state.stopped and dtg < SUCCESS_DISTANCE_M
    return Metrics(dtg, success, spl(success, state.geodesic_start_m, state.path_length_m))
