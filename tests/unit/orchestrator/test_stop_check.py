"""A verified stop: a ghost goal is dropped on approach and the agent explores on; a real goal
is stopped at once re-detected within the success distance; the old rule stops at the ghost; a
goal the agent cannot get nearer is stopped at where it stands within reach, never dropped."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from objnav.contracts.common import Action, Camera, Detection, Pose
from objnav.contracts.detector import DetectResponse
from objnav.contracts.mapper import (
    DetectionsResponse,
    ForgetObjectResponse,
    Frontier,
    FrontiersResponse,
    LocalisedDetection,
    ObjectInstance,
    ObjectsResponse,
    ObservationResponse,
)
from objnav.contracts.orchestrator import EpisodeSpec, Policy, StopReason, StopRule
from objnav.contracts.planner import GoalKind, PlanRequest, PlanResponse, PlanStatus
from objnav.contracts.sim import EpisodeStep
from objnav.geometry import MapGeometry
from services.orchestrator.agent import LoopState, StepLogic, Trajectory
from services.orchestrator.core.stop_check import (
    SUCCESS_DISTANCE_M,
    GoalCheck,
    Verdict,
    blocked_near,
    check_blocked_stop,
    check_stop,
)
from services.orchestrator.retry import Caller
from tests.unit.orchestrator.literals import frontiers_response, plan_response

GEO = MapGeometry()
COUCH_NEAR_XY_M = (3.0, 0.0)  # the couch's nearest cell, 3 m east of the start
COUCH = ObjectInstance(
    category="couch",
    cells=12,
    centroid_cell=(480.0, 544.0),
    x_m=3.2,
    y_m=0.0,
    nearest_cell=(480, 540),
    distance_m=3.0,
    max_confidence=1.0,
    frame_keys=["f0", "f1"],
)
WEST = Frontier(
    id="r480c420",
    rank=0,
    cell=(480, 420),
    x_m=-3.0,
    y_m=0.0,
    centroid_cell=(480.0, 420.0),
    centroid_xy_m=(-3.0, 0.0),
    size_cells=10,
    distance_m=3.0,
    utility=18.0,
    cells=[(480, 420)],
    observation_keys=[],
    observation_indices=[],
)


def landed(
    range_m: float, xy: tuple[float, float] = COUCH_NEAR_XY_M, confidence: float = 0.8
) -> LocalisedDetection:
    return LocalisedDetection(
        index=0,
        category="couch",
        confidence=confidence,
        cells=12,
        nearest_range_m=range_m,
        nearest_xy_m=xy,
        centroid_xy_m=(3.2, 0.0),
    )


# -- the rule alone -------------------------------------------------------------------------
def test_a_goal_re_detected_within_the_success_distance_is_a_stop() -> None:
    pose = Pose(x_m=2.2, y_m=0.0, heading_rad=0.0)
    decision = check_stop(GoalCheck(), COUCH, [landed(0.8)], "couch", pose, 0.05, (480, 480))
    assert decision.verdict == Verdict.STOP and decision.action == Action.STOP


def test_a_detection_elsewhere_or_of_another_category_is_not_the_goal() -> None:
    pose = Pose(x_m=2.2, y_m=0.0, heading_rad=0.0)
    elsewhere = landed(0.8, xy=(2.2, 2.0)).model_copy(update={"centroid_xy_m": (2.4, 2.1)})
    chair = landed(0.8).model_copy(update={"category": "chair"})
    decision = check_stop(GoalCheck(), COUCH, [elsewhere, chair], "couch", pose, 0.05, (480, 480))
    assert decision.verdict == Verdict.ACT and decision.action == Action.LOOK_DOWN


def test_a_range_inside_the_success_distance_but_past_the_stop_margin_moves_closer() -> None:
    pose = Pose(x_m=2.05, y_m=0.0, heading_rad=0.0)
    decision = check_stop(GoalCheck(), COUCH, [landed(0.95)], "couch", pose, 0.05, (480, 480))
    assert decision.verdict == Verdict.ACT and decision.action == Action.MOVE_FORWARD


def test_within_the_success_distance_it_stops_once_closer_is_not_to_be_had() -> None:
    pose = Pose(x_m=2.05, y_m=0.0, heading_rad=0.0)
    blocked = check_stop(GoalCheck(), COUCH, [landed(0.95)], "couch", pose, 0.05, (480, 480), collided=True)
    assert blocked.verdict == Verdict.STOP and "the last move failed" in blocked.why
    check = GoalCheck()
    decisions = [check_stop(check, COUCH, [landed(0.95)], "couch", pose, 0.05, (480, 480)) for _ in range(4)]
    assert [d.action for d in decisions[:3]] == [Action.MOVE_FORWARD] * 3
    assert decisions[3].verdict == Verdict.STOP and "after 3 moves closer" in decisions[3].why
    # beyond the success distance a failed move is no reason to stop
    far = check_stop(GoalCheck(), COUCH, [landed(1.05)], "couch", pose, 0.05, (480, 480), collided=True)
    assert far.verdict == Verdict.ACT


def test_the_range_is_the_most_confident_detection_on_the_instance_not_the_nearest() -> None:
    # a loose box of the same couch, scored lower, that takes in the table in front of it
    pose = Pose(x_m=1.7, y_m=0.0, heading_rad=0.0)
    tight, loose = landed(1.3, confidence=0.8), landed(0.7, xy=(2.4, 0.0), confidence=0.45)
    decision = check_stop(GoalCheck(), COUCH, [loose, tight], "couch", pose, 0.05, (480, 480))
    assert decision.verdict == Verdict.ACT and decision.action == Action.MOVE_FORWARD
    assert "1.30 m" in decision.why
    # the tighter box within range is a stop, whatever the looser one says
    near, looser = landed(0.8, confidence=0.8), landed(1.4, confidence=0.45)
    decision = check_stop(GoalCheck(), COUCH, [looser, near], "couch", pose, 0.05, (480, 480))
    assert decision.verdict == Verdict.STOP


def test_too_far_by_depth_moves_closer_then_gives_up() -> None:
    pose, check = Pose(x_m=1.5, y_m=0.0, heading_rad=0.0), GoalCheck()
    actions = [check_stop(check, COUCH, [landed(1.5)], "couch", pose, 0.05, (480, 480)) for _ in range(4)]
    assert [d.action for d in actions[:3]] == [Action.MOVE_FORWARD] * 3
    assert actions[3].verdict == Verdict.DROP


def test_a_goal_re_detected_far_is_approached_while_the_range_falls() -> None:
    # Re-detected at 1.8 m where the planner would stop (its cells put the couch nearer): each
    # move closer brings the range down by a step, so the agent keeps going and stops in range,
    # where three moves would have left it at 1.05 m and dropped a real couch.
    pose, check = Pose(x_m=1.2, y_m=0.0, heading_rad=0.0), GoalCheck()
    decisions = [
        check_stop(check, COUCH, [landed(r)], "couch", pose, 0.05, (480, 480))
        for r in (1.8, 1.55, 1.3, 1.05, 0.85)
    ]
    assert [d.action for d in decisions[:4]] == [Action.MOVE_FORWARD] * 4
    assert decisions[4].verdict == Verdict.STOP


def test_turns_towards_a_goal_re_detected_far_are_not_moves_closer() -> None:
    # The couch lies 40 deg to the left: the agent turns once before it moves; the three moves
    # closer are forward moves.
    pose, check = Pose(x_m=1.5, y_m=-1.26, heading_rad=0.0), GoalCheck()
    decisions = []
    for _ in range(6):
        decision = check_stop(check, COUCH, [landed(1.5)], "couch", pose, 0.05, (480, 480))
        decisions.append(decision)
        if decision.action == Action.TURN_LEFT:
            pose = pose.model_copy(update={"heading_rad": pose.heading_rad + math.radians(30)})
    actions = [d.action for d in decisions]
    assert actions[:4] == [Action.TURN_LEFT, Action.MOVE_FORWARD, Action.MOVE_FORWARD, Action.MOVE_FORWARD], (
        actions
    )
    assert decisions[4].verdict == Verdict.DROP, "no closer after three moves: dropped"


def test_a_goal_behind_the_agent_is_turned_to_by_the_shorter_side() -> None:
    facing_north = Pose(x_m=2.2, y_m=0.0, heading_rad=math.pi / 2)  # the couch is to the right
    decision = check_stop(GoalCheck(), COUCH, [], "couch", facing_north, 0.05, (480, 480))
    assert decision.action == Action.TURN_RIGHT


def test_faced_and_looked_down_without_a_detection_drops_and_looks_up() -> None:
    check = GoalCheck()
    level = Pose(x_m=2.2, y_m=0.0, heading_rad=0.0)
    assert check_stop(check, COUCH, [], "couch", level, 0.05, (480, 480)).action == Action.LOOK_DOWN
    down = Pose(x_m=2.2, y_m=0.0, heading_rad=0.0, tilt_rad=-math.pi / 6)
    decision = check_stop(check, COUCH, [], "couch", down, 0.05, (480, 480))
    assert decision.verdict == Verdict.DROP and decision.action == Action.LOOK_UP


def test_blocked_within_reach_needs_a_failed_move_or_an_unreachable_goal() -> None:
    near = COUCH.model_copy(update={"distance_m": 0.95})
    far = COUCH.model_copy(update={"distance_m": 1.3})
    assert blocked_near(near, PlanStatus.MOVING, collided=True)
    assert blocked_near(near, PlanStatus.UNREACHABLE, collided=False)
    assert not blocked_near(near, PlanStatus.MOVING, collided=False)  # the way is open: go closer
    assert not blocked_near(far, PlanStatus.UNREACHABLE, collided=True)  # out of reach: keep looking


def test_blocked_stops_within_its_range_and_otherwise_leaves_the_plan_alone() -> None:
    pose = Pose(x_m=1.95, y_m=0.0, heading_rad=0.0)
    stop = check_blocked_stop(GoalCheck(), COUCH, [landed(0.95)], "couch", pose, 0.05, (480, 480))
    assert stop is not None and stop.verdict == Verdict.STOP
    too_far = check_blocked_stop(GoalCheck(), COUCH, [landed(1.05)], "couch", pose, 0.05, (480, 480))
    assert too_far is None
    faced_unseen = check_blocked_stop(GoalCheck(), COUCH, [], "couch", pose, 0.05, (480, 480))
    assert faced_unseen is None  # hidden by what blocks the way, perhaps: never dropped here


def test_blocked_turns_towards_a_goal_out_of_view_a_bounded_number_of_times() -> None:
    check, facing_north = GoalCheck(), Pose(x_m=1.95, y_m=0.0, heading_rad=math.pi / 2)
    decisions = [
        check_blocked_stop(check, COUCH, [], "couch", facing_north, 0.05, (480, 480)) for _ in range(14)
    ]
    assert all(d is not None and d.action == Action.TURN_RIGHT for d in decisions[:12])
    assert decisions[12:] == [None, None]


# -- the loop, on a small world -----------------------------------------------------------
@dataclass
class World:
    """The agent's pose, a couch 3 m east that the detector sees (``real``) or saw twice only."""

    real: bool
    pose: Pose = field(default_factory=lambda: Pose(x_m=0.0, y_m=0.0, heading_rad=0.0))
    frame: int = 0
    wall_x_m: float | None = None
    """A forward move that would end east of this fails (a door too narrow for the agent)."""
    collided: bool = False
    forgotten: list[tuple[str, tuple[int, int]]] = field(default_factory=list)

    def couch_in_view(self) -> float | None:
        """Range to the couch by depth when it lies in the camera's view, else None."""
        dx, dy = COUCH_NEAR_XY_M[0] - self.pose.x_m, COUCH_NEAR_XY_M[1] - self.pose.y_m
        bearing = math.atan2(dy, dx) - self.pose.heading_rad
        in_view = abs(math.atan2(math.sin(bearing), math.cos(bearing))) < math.radians(39.5)
        return math.hypot(dx, dy) if in_view else None

    # the mapper
    def integrate(self, episode_id: str, frame_key: str, pose: Pose, **_: object) -> ObservationResponse:
        return ObservationResponse(
            episode_id=episode_id,
            observation_index=self.frame,
            map_version=self.frame,
            agent_cell=GEO.cell_of(pose.x_m, pose.y_m),
            mapped_points=0,
            new_obstacle_cells=0,
            new_explored_cells=0,
            explored_cells=0,
            invalid_depth_px=0,
            collision_cells=0,
        )

    def add_detections(self, episode_id: str, frame_key: str, dets: object) -> DetectionsResponse:
        range_m = self.couch_in_view()
        localised = [landed(round(range_m, 3))] if range_m is not None else []
        return DetectionsResponse(
            episode_id=episode_id, frame_key=frame_key, cells_added={}, localised=localised
        )

    def objects(
        self, episode_id: str, category: str | None = None, outline_of: str | None = None
    ) -> ObjectsResponse:
        distance_m = math.hypot(COUCH_NEAR_XY_M[0] - self.pose.x_m, COUCH_NEAR_XY_M[1] - self.pose.y_m)
        found = [] if self.forgotten else [COUCH.model_copy(update={"distance_m": distance_m})]
        return ObjectsResponse(episode_id=episode_id, agent_cell=(480, 480), instances={"couch": found})

    def forget_object(self, episode_id: str, category: str, cell: tuple[int, int]) -> ForgetObjectResponse:
        self.forgotten.append((category, cell))
        return ForgetObjectResponse(episode_id=episode_id, category=category, cells_removed=12)

    def frontiers(self, episode_id: str, **_: object) -> FrontiersResponse:
        return frontiers_response(episode_id, [WEST], observations=1)

    def layout_map(self, episode_id: str) -> object:
        raise AssertionError("not used")

    # the detector: a real couch whenever in view; a ghost in the first two frames only
    def detect(self, frame_key: str) -> DetectResponse:
        seen = self.couch_in_view() is not None and (self.real or frame_key in ("f0", "f1"))
        couch = Detection(category="couch", confidence=1.0, box_xyxy_px=(300, 200, 340, 260), source="test")
        return DetectResponse(
            frame_key=frame_key,
            model="test",
            detections=[couch] if seen else [],
            image_width_px=640,
            image_height_px=480,
        )

    # the planner: straight east to an object goal, stop within 0.75 m of its cell
    def plan(self, request: PlanRequest) -> PlanResponse:
        goal_cell = request.goal.cells[0] if request.goal.cells else (480, 480)
        gx, gy = GEO.xy_of(*goal_cell)
        reached = (
            request.goal.kind == GoalKind.OBJECT
            and math.hypot(gx - request.pose.x_m, gy - request.pose.y_m) <= 0.75
        )
        action = Action.STOP if reached else Action.MOVE_FORWARD
        if request.goal.kind != GoalKind.OBJECT:
            action = Action.TURN_LEFT  # heading for the west frontier
        return plan_response(action, PlanStatus.REACHED if reached else PlanStatus.MOVING)

    def act(self, action: Action) -> None:
        p, self.collided = self.pose, False
        if action == Action.MOVE_FORWARD:
            x_m = p.x_m + 0.25 * math.cos(p.heading_rad)
            if self.wall_x_m is not None and x_m > self.wall_x_m:
                self.collided = True
            else:
                p = p.model_copy(update={"x_m": x_m, "y_m": p.y_m + 0.25 * math.sin(p.heading_rad)})
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            sign = 1 if action == Action.TURN_LEFT else -1
            p = p.model_copy(update={"heading_rad": p.heading_rad + sign * math.pi / 6})
        elif action in (Action.LOOK_DOWN, Action.LOOK_UP):
            sign = -1 if action == Action.LOOK_DOWN else 1
            p = p.model_copy(update={"tilt_rad": p.tilt_rad + sign * math.pi / 6})
        self.pose, self.frame = p, self.frame + 1


@dataclass
class WorldPorts:
    world: World

    @property
    def mapper(self) -> World:
        return self.world

    @property
    def detector(self) -> World:
        return self.world

    @property
    def scorer(self) -> World:
        return self.world

    @property
    def planner(self) -> World:
        return self.world


def run(
    real: bool, stop_rule: StopRule = StopRule.VERIFIED, steps: int = 40, wall_x_m: float | None = None
) -> tuple[World, LoopState, Trajectory, list[Action]]:
    world = World(real=real, wall_x_m=wall_x_m)
    spec = EpisodeSpec(scene="procgen:1", goal="couch", policy=Policy.NEAREST_FRONTIER, stop_rule=stop_rule)
    logic = StepLogic(WorldPorts(world), Caller(), pipeline=False)  # type: ignore[arg-type]

    def observation() -> EpisodeStep:
        return EpisodeStep(
            episode_id="ep",
            scene=spec.scene,
            goal=spec.goal,
            step=world.frame,
            pose=world.pose,
            collided=world.collided,
            frame_key=f"f{world.frame}",
            camera=Camera(),
        )

    state, trajectory, actions = (
        LoopState(spec, "ep", observation(), np.random.default_rng(0)),
        Trajectory(),
        [],
    )
    for _ in range(steps):
        action = logic.step(state, trajectory, teleport=world.frame == 0)
        actions.append(action)
        if action == Action.STOP:
            break
        world.act(action)
        state.step = observation()
    return world, state, trajectory, actions


def test_a_ghost_goal_is_dropped_on_approach_and_the_agent_does_not_stop_there() -> None:
    world, state, trajectory, actions = run(real=False)
    assert Action.STOP not in actions
    assert world.forgotten == [("couch", (480, 540))] and state.goals_dropped == 1
    assert [c["verdict"] for c in trajectory.goal_checks] == ["act", "drop"]  # looked down, then dropped
    drop = actions.index(Action.LOOK_DOWN) + 1
    assert actions[drop] == Action.LOOK_UP  # level again before exploring
    later = [g for g in trajectory.goals[drop + 1 :] if g is not None]
    assert later and all(g["kind"] == "frontier" for g in later)  # exploration resumed
    assert state.stop_reason is None


def test_a_real_goal_is_stopped_at_once_re_detected_within_the_success_distance() -> None:
    world, state, trajectory, actions = run(real=True)
    assert actions[-1] == Action.STOP and world.forgotten == []
    assert state.stop_reason == StopReason.VERIFIED_GOAL
    assert world.couch_in_view() is not None and world.couch_in_view() <= 1.0  # type: ignore[operator]
    assert trajectory.goal_checks[-1]["verdict"] == "stop"
    # what the stop read is recorded with it: the frame's couch detections as the mapper ranged them
    (seen,) = trajectory.goal_checks[-1]["detections"]
    assert seen["range_m"] == round(world.couch_in_view(), 3) and seen["confidence"] == 0.8  # type: ignore[arg-type]


def test_the_planner_rule_stops_at_the_ghost_as_before_issue_19() -> None:
    world, state, trajectory, actions = run(real=False, stop_rule=StopRule.PLANNER)
    assert actions[-1] == Action.STOP and world.forgotten == [] and trajectory.goal_checks == []
    assert state.stop_reason == StopReason.PLANNER_STOP
    assert abs(world.pose.x_m - 2.25) < 1e-6  # 0.75 m short of a couch that is not there


def test_a_goal_behind_a_door_too_narrow_is_stopped_at_from_where_the_agent_is_blocked() -> None:
    world, state, trajectory, actions = run(real=True, wall_x_m=2.1)  # blocked at x 2.0, 1.0 m short
    assert actions[-1] == Action.STOP and world.forgotten == []
    assert state.stop_reason == StopReason.BLOCKED_GOAL
    assert abs(world.pose.x_m - 2.0) < 1e-6 and actions[-2] == Action.MOVE_FORWARD  # the move that failed
    assert trajectory.goal_checks[-1]["blocked"] is True and trajectory.goal_checks[-1]["verdict"] == "stop"


def test_blocked_out_of_reach_or_under_the_planner_rule_is_no_stop() -> None:
    world, state, _, actions = run(real=True, wall_x_m=1.85)  # blocked at x 1.75, 1.25 m short
    assert Action.STOP not in actions and world.forgotten == [] and state.stop_reason is None
    assert 3.0 - world.pose.x_m > SUCCESS_DISTANCE_M
    world, state, _, actions = run(real=True, wall_x_m=2.1, stop_rule=StopRule.PLANNER)
    assert Action.STOP not in actions and state.stop_reason is None


def test_eval_tables_say_why_episodes_stopped() -> None:
    from services.orchestrator.core.summary import format_stop_reasons, stop_reasons

    base = {"policy": "nearest-frontier", "detector": "ground-truth", "goal": "couch"}
    records = [
        {**base, "stop_reason": "verified-goal", "goals_dropped": 1},
        {**base, "stop_reason": "max-steps", "goals_dropped": 2},
        {**base, "stop_reason": "verified-goal"},
        {**base},  # written before stop_reason existed
    ]
    counts = stop_reasons(records)
    assert counts == {
        "nearest-frontier (ground-truth)": {
            "verified-goal": 2,
            "max-steps": 1,
            "unrecorded": 1,
            "goals dropped": 3,
        }
    }
    table = format_stop_reasons(counts)
    assert "| method | max-steps | unrecorded | verified-goal | goals dropped |" in table
    assert "| nearest-frontier (ground-truth) | 1 | 1 | 2 | 3 |" in table
