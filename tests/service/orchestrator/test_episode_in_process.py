"""Episodes through every real core in process (no HTTP, no Redis): the loop, policies, records."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from objnav.clients.planner import PlannerClient
from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, Policy
from objnav.errors import ObjnavError
from objnav.testing import free_port
from services.orchestrator.episode import EpisodeRunner
from services.orchestrator.outputs import run_episode
from services.orchestrator.ports import Ports
from services.orchestrator.retry import Caller
from services.orchestrator.wiring import Wired, local_ports

SCENE = "procgen:100000"


@pytest.fixture(scope="module")
def wired() -> Iterator[Wired]:
    with local_ports(DetectorKind.GROUND_TRUTH) as w:
        yield w


def test_llm_frontier_episode_records_decisions_and_writes_outputs(wired: Wired, tmp_path: Path) -> None:
    spec = EpisodeSpec(
        scene=SCENE, goal="bed", policy=Policy.LLM_FRONTIER, detector=DetectorKind.GROUND_TRUTH, max_steps=25
    )
    result = run_episode(wired, spec, tmp_path, animate=True)
    assert result.failure_reason is None
    assert 0 < result.steps <= 25 and result.geodesic_start_m >= 3.0
    assert set(result.timings_ms) >= {"sim", "mapper", "detector", "planner"}
    trajectory = json.loads((tmp_path / "trajectory.json").read_text())
    assert len(trajectory["actions"]) == result.steps
    assert len(trajectory["poses"]) == result.steps + 1
    first = trajectory["decisions"][0]
    assert first["step"] == 0 and first["chosen"] in {f["id"] for f in first["frontiers"]}
    assert first["rule"] in {"score>high", "first score>low", "utility"}
    scored = [f for d in trajectory["decisions"] for f in d["frontiers"] if f.get("score") is not None]
    assert scored, "the language model scored no frontier"
    assert all(f["context"].startswith("A room containing") for f in scored)
    for name in ("result.json", "topdown.png", "animation.gif"):
        assert (tmp_path / name).stat().st_size > 0


@pytest.mark.parametrize(
    "policy",
    [
        Policy.NEAREST_FRONTIER,
        Policy.RANDOM_WALK,
        Policy.RANDOM_MAP_SAMPLE,
        Policy.RANDOM_RGB,
        Policy.ITEM_LLM,
        Policy.LLM_VALUE,
        Policy.LLM_VALUE_RANDOM_RGB,
    ],
)
def test_every_policy_runs(wired: Wired, policy: Policy) -> None:
    spec = EpisodeSpec(
        scene=SCENE, goal="tv", policy=policy, detector=DetectorKind.GROUND_TRUTH, max_steps=12
    )
    result, trajectory = EpisodeRunner(wired.ports).run(spec)
    assert result.failure_reason is None and result.steps == 12
    if policy == Policy.RANDOM_WALK:
        assert set(trajectory.actions) <= {"move_forward", "turn_left", "turn_right"}
    else:
        assert trajectory.decisions


def test_llm_value_records_every_offer_s_value_and_its_sources(wired: Wired) -> None:
    spec = EpisodeSpec(
        scene=SCENE, goal="bed", policy=Policy.LLM_VALUE, detector=DetectorKind.GROUND_TRUTH, max_steps=25
    )
    result, trajectory = EpisodeRunner(wired.ports).run(spec)
    assert result.failure_reason is None
    offers = [d for d in trajectory.decisions if d.get("rule") == "value"]
    assert offers, "llm-value made no frontier decision"
    rows = [f for d in offers for f in d["frontiers"]]
    assert all(0.0 <= f["score"] <= 1.0 and isinstance(f["sources"], dict) for f in rows)
    assert all(set(f["sources"]) <= {"views", "region", "map-objects"} for f in rows)
    assert any(f["sources"] for f in rows), "no frontier got a context"
    for decision in offers:  # the recorded choice is the offer of highest priority
        best = max(decision["frontiers"], key=lambda f: (f["priority"], -f["rank"]))
        assert decision["chosen"] == best["id"]


def test_unknown_goal_is_refused_before_any_step(wired: Wired) -> None:
    spec = EpisodeSpec(scene=SCENE, goal="giraffe", max_steps=5, detector=DetectorKind.GROUND_TRUTH)
    with pytest.raises(ObjnavError) as info:
        EpisodeRunner(wired.ports).run(spec)
    assert info.value.status == 422


def test_a_service_that_stays_down_fails_the_episode_with_a_reason(wired: Wired) -> None:
    with httpx.Client(base_url=f"http://127.0.0.1:{free_port()}", timeout=1.0) as dead:
        ports = Ports(
            wired.ports.sim, wired.ports.mapper, wired.ports.detector, wired.ports.scorer, PlannerClient(dead)
        )
        runner = EpisodeRunner(ports, caller=Caller(window_s=0.05, first_backoff_s=0.01))
        spec = EpisodeSpec(scene=SCENE, goal="bed", max_steps=10, detector=DetectorKind.GROUND_TRUTH)
        result, _ = runner.run(spec)
    assert result.failure_reason is not None and result.failure_reason.startswith(
        "planner: UPSTREAM_UNAVAILABLE"
    )
    assert result.success is False


def test_results_carry_the_scenes_protocol(wired: Wired) -> None:
    spec = EpisodeSpec(
        scene="gibson:Allensville",
        goal="bed",
        policy=Policy.NEAREST_FRONTIER,
        detector=DetectorKind.GROUND_TRUTH,
        max_steps=3,
    )
    result, _ = EpisodeRunner(wired.ports).run(spec)
    assert result.protocol == "gibson-semexp"
    procgen = EpisodeSpec(scene=SCENE, goal="bed", detector=DetectorKind.GROUND_TRUTH, max_steps=2)
    assert EpisodeRunner(wired.ports).run(procgen)[0].protocol == "objnav-procgen"


class _OneFrontierUnreachable:
    """The real planner, except that the first frontier goal it is asked for is unreachable."""

    def __init__(self, planner: object) -> None:
        self.planner = planner
        self.blocked: list[list[int]] | None = None
        self.asked_blocked = 0

    def plan(self, request: object) -> object:
        from objnav.contracts.planner import GoalKind, PlanStatus

        goal = request.goal  # type: ignore[attr-defined]
        if goal.kind == GoalKind.FRONTIER and self.blocked is None:
            self.blocked = goal.cells
        if goal.kind == GoalKind.FRONTIER and goal.cells == self.blocked:
            self.asked_blocked += 1
            real = self.planner.plan(request)  # type: ignore[attr-defined]
            return real.model_copy(update={"status": PlanStatus.UNREACHABLE, "action": None})
        return self.planner.plan(request)  # type: ignore[attr-defined]


def test_a_frontier_found_unreachable_is_not_chosen_again_for_a_while(wired: Wired) -> None:
    import dataclasses

    from services.orchestrator.episode import UNREACHABLE_COOLDOWN_STEPS

    planner = _OneFrontierUnreachable(wired.ports.planner)
    ports = dataclasses.replace(wired.ports, planner=planner)  # type: ignore[arg-type]
    spec = EpisodeSpec(
        scene=SCENE, goal="tv", policy=Policy.NEAREST_FRONTIER, detector=DetectorKind.GROUND_TRUTH,
        max_steps=15,
    )
    result, trajectory = EpisodeRunner(ports).run(spec)
    assert result.failure_reason is None
    first = trajectory.decisions[0]
    blocked_id = first["chosen"]
    assert planner.asked_blocked == 1  # asked once, then left alone
    later = [d for d in trajectory.decisions[1:] if d["step"] < UNREACHABLE_COOLDOWN_STEPS]
    assert later and all(d.get("chosen") != blocked_id for d in later)
    assert blocked_id in later[0].get("excluded", [])


class _FalseGoalOnce:
    """The real detector, plus one false detection of the goal in the frame of step ``at``: the
    first real object of that frame, mistaken for the goal."""

    def __init__(self, detector: object, goal: str, at: int) -> None:
        self.detector, self.goal, self.at, self.calls = detector, goal, at, 0

    def detect(self, frame_key: str) -> object:
        from objnav.contracts.common import Detection

        real = self.detector.detect(frame_key)  # type: ignore[attr-defined]
        self.calls += 1
        if self.calls - 1 != self.at:  # call 0 is the start frame
            return real
        assert real.detections, "the test needs a frame with an object to mistake for the goal"
        seen = real.detections[0]  # mistaken for the goal: a box with depth on a real object
        ghost = Detection(category=self.goal, confidence=0.9, box_xyxy_px=seen.box_xyxy_px, source="test")
        return real.model_copy(update={"detections": [*real.detections, ghost]})


@pytest.mark.parametrize("min_frames", [1, 2])
def test_a_goal_seen_in_one_frame_only_is_gone_to_only_at_first_sight(wired: Wired, min_frames: int) -> None:
    import dataclasses

    detector = _FalseGoalOnce(wired.ports.detector, goal="toilet", at=4)  # a frame with depth in the box
    ports = dataclasses.replace(wired.ports, detector=detector)  # type: ignore[arg-type]
    spec = EpisodeSpec(
        scene=SCENE, goal="toilet", policy=Policy.NEAREST_FRONTIER, detector=DetectorKind.GROUND_TRUTH,
        max_steps=8, goal_min_frames=min_frames,
    )  # fmt: skip
    result, trajectory = EpisodeRunner(ports).run(spec)
    assert result.failure_reason is None and result.goal_min_frames == min_frames
    went_for_object = [g for g in trajectory.goals if g and g["kind"] == "object"]
    if min_frames == 1:  # the thesis's rule: the ghost becomes the goal at once
        assert result.goal_seen_at_step == 4 and went_for_object
    else:  # seen in one frame only: the agent keeps exploring
        assert result.goal_seen_at_step is None and not went_for_object


class _FirstFrontierReached:
    """The real planner, except that the first frontier goal it is asked for is reported reached
    at once, and stays on offer (the mapper still lists it)."""

    def __init__(self, planner: object) -> None:
        self.planner = planner
        self.reached: list[list[int]] | None = None
        self.asked_reached = 0

    def plan(self, request: object) -> object:
        from objnav.contracts.planner import GoalKind, PlanStatus

        goal = request.goal  # type: ignore[attr-defined]
        if goal.kind == GoalKind.FRONTIER and self.reached is None:
            self.reached = goal.cells
        real = self.planner.plan(request)  # type: ignore[attr-defined]
        if goal.kind == GoalKind.FRONTIER and goal.cells == self.reached:
            self.asked_reached += 1
            return real.model_copy(update={"status": PlanStatus.REACHED, "action": None})
        return real


def test_a_frontier_reached_is_never_chosen_again(wired: Wired) -> None:
    import dataclasses

    planner = _FirstFrontierReached(wired.ports.planner)
    ports = dataclasses.replace(wired.ports, planner=planner)  # type: ignore[arg-type]
    spec = EpisodeSpec(
        scene=SCENE, goal="tv", policy=Policy.NEAREST_FRONTIER, detector=DetectorKind.GROUND_TRUTH,
        max_steps=30,
    )
    result, trajectory = EpisodeRunner(ports).run(spec)
    assert result.failure_reason is None
    reached_id = trajectory.decisions[0]["chosen"]
    assert planner.asked_reached == 1  # the loop moved on at once and never came back
    assert all(d.get("chosen") != reached_id for d in trajectory.decisions[1:])


def test_a_ground_truth_episode_stops_at_a_verified_goal_and_says_so(wired: Wired) -> None:
    """procgen:100000's couch (issue 19's runs: found in 41 steps): the ground-truth detections carry
    masks, the stop is verified by depth, the record says why the episode ended."""
    spec = EpisodeSpec(
        scene="procgen:100000", goal="couch", policy=Policy.NEAREST_FRONTIER,
        detector=DetectorKind.GROUND_TRUTH, max_steps=80,
    )  # fmt: skip
    result, trajectory = EpisodeRunner(wired.ports).run(spec)
    assert result.failure_reason is None and result.success and trajectory.actions[-1] == "stop"
    assert result.stop_rule == "verified" and result.stop_reason == "verified-goal"
    assert result.goals_dropped == 0
    assert trajectory.goal_checks and trajectory.goal_checks[-1]["verdict"] == "stop"
    recorded = [d for dets in trajectory.detections.values() for d in dets]
    assert recorded and all("mask" not in d for d in recorded)  # masks stay out of the record
