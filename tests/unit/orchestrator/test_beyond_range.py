"""With no frontier in range left, the agent goes to the nearest one beyond the range (the mapper's
``beyond_range`` answer), and samples a random point only when there is none of those either."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from objnav.contracts.common import Action, Camera, Pose
from objnav.contracts.mapper import Frontier, FrontiersResponse
from objnav.contracts.orchestrator import EpisodeSpec, Policy
from objnav.contracts.planner import GoalKind, PlanRequest, PlanResponse, PlanStatus
from objnav.contracts.sim import EpisodeStep
from services.orchestrator.agent import LoopState, StepLogic, Trajectory
from services.orchestrator.retry import Caller
from tests.unit.orchestrator.literals import frontier, frontiers_response, plan_response

NEAR_FAR = frontier(480, 600, size_cells=12, distance_m=6.0)
FAR_FAR = frontier(300, 480, size_cells=12, distance_m=9.0)


@dataclass
class Ports:
    """A mapper with nothing in range and ``far`` beyond it; a planner that always moves on."""

    far: list[Frontier]
    asked: list[bool] = field(default_factory=list)

    def frontiers(self, episode_id: str, *, beyond_range: bool = False, **_: object) -> FrontiersResponse:
        self.asked.append(beyond_range)
        return frontiers_response(episode_id, self.far if beyond_range else [])

    def plan(self, request: PlanRequest) -> PlanResponse:
        return plan_response(Action.MOVE_FORWARD, PlanStatus.MOVING)

    @property
    def mapper(self) -> Ports:
        return self

    @property
    def planner(self) -> Ports:
        return self

    detector = scorer = mapper


def decide(ports: Ports, beyond_range: bool = True, reached: tuple[int, int] | None = None) -> tuple[
    LoopState, Trajectory
]:
    spec = EpisodeSpec(scene="procgen:1", goal="bed", policy=Policy.NEAREST_FRONTIER)
    step = EpisodeStep(
        episode_id="ep", scene=spec.scene, goal=spec.goal, step=5, frame_key="f5",
        pose=Pose(x_m=0.0, y_m=0.0, heading_rad=0.0), camera=Camera(),
    )
    state = LoopState(spec, "ep", step, np.random.default_rng(0))
    if reached is not None:
        state.frontier_memory.reached(reached)
    trajectory = Trajectory()
    logic = StepLogic(ports, Caller(), pipeline=False, beyond_range=beyond_range)  # type: ignore[arg-type]
    assert logic.decide(state, trajectory) == Action.MOVE_FORWARD
    return state, trajectory


def test_the_nearest_frontier_beyond_range_is_the_goal() -> None:
    ports = Ports(far=[NEAR_FAR, FAR_FAR])
    state, trajectory = decide(ports)
    assert ports.asked == [False, True]
    assert state.goal is not None and state.goal.kind == GoalKind.FRONTIER
    assert state.goal.cells == [NEAR_FAR.cell] and state.goal_frontier_id == NEAR_FAR.id
    [decision] = trajectory.decisions
    assert decision["rule"] == "no frontier in range: nearest beyond range"
    assert decision["chosen"] == NEAR_FAR.id and len(decision["frontiers"]) == 2


def test_a_frontier_beyond_range_already_reached_is_not_gone_to_again() -> None:
    state, trajectory = decide(Ports(far=[NEAR_FAR, FAR_FAR]), reached=NEAR_FAR.cell)
    assert state.goal is not None and state.goal.cells == [FAR_FAR.cell]
    assert trajectory.decisions[0]["excluded"] == [NEAR_FAR.id]


@pytest.mark.parametrize("far, beyond_range", [([], True), ([NEAR_FAR], False)])
def test_without_one_the_agent_samples_a_random_point(far: list[Frontier], beyond_range: bool) -> None:
    ports = Ports(far=far)
    state, trajectory = decide(ports, beyond_range=beyond_range)
    assert state.goal is not None and state.goal.kind == GoalKind.POINT
    assert trajectory.decisions[0]["rule"] == "no frontier: random sample"
    assert ports.asked == ([False, True] if beyond_range else [False])
