"""The robot step API (``/v1/agents``): the orchestrator app in process over a real Redis, with the
real mapper and planner apps in process and the ground-truth detector.

Frames come from an episode recorded in process (every core, no HTTP); replayed through the API
they must give the same actions as the episode loop gave.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav.clients.agents import AgentClient, array_part, png_part
from objnav.clients.mapper import MapperClient
from objnav.clients.planner import PlannerClient
from objnav.contracts.agents import AgentRequest
from objnav.contracts.common import Camera, Pose
from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, Policy
from objnav.contracts.scorer import ScoreDescriptionsRequest, ScoreResponse
from objnav.errors import ObjnavError, UpstreamUnavailableError
from objnav.store import Store
from services.mapper.app import create_app as create_mapper
from services.mapper.settings import MapperSettings
from services.orchestrator.agent import AgentPorts
from services.orchestrator.app import create_app
from services.orchestrator.episode import EpisodeRunner
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import SessionPorts, _ground_truth_detector, local_ports
from services.planner.app import create_app as create_planner
from services.planner.settings import PlannerSettings

SCENE = "procgen:100000"
STEPS = 30


@dataclasses.dataclass
class Recorded:
    spec: EpisodeSpec
    camera: Camera
    actions: list[str]
    frames: list[dict[str, Any]]
    """Per step: rgb, depth, semantic, instance_categories, pose, collided."""


class NoScorer:
    """Fake: nearest-frontier never scores; a call would mean the API ran another policy."""

    def score_descriptions(self, request: ScoreDescriptionsRequest) -> ScoreResponse:
        raise AssertionError("the scorer was called")


@pytest.fixture(scope="module")
def recorded() -> Recorded:
    spec = EpisodeSpec(
        scene=SCENE,
        goal="bed",
        policy=Policy.NEAREST_FRONTIER,
        detector=DetectorKind.GROUND_TRUTH,
        max_steps=STEPS,
        seed=4,
    )
    with local_ports(DetectorKind.GROUND_TRUTH) as wired:
        result, trajectory = EpisodeRunner(wired.ports).run(spec)
        assert result.failure_reason is None
        frames = []
        for i, key in enumerate(trajectory.frame_keys[: len(trajectory.actions)]):
            channels = wired.store.get_frame(key, ["rgb", "depth", "semantic"])
            meta = wired.store.get_frame_meta(key)
            frames.append(
                {
                    **channels,
                    "instance_categories": meta["instance_categories"],
                    "pose": Pose(**trajectory.poses[i]),
                    "collided": trajectory.collided[i],
                }
            )
        camera = Camera(**wired.store.get_frame_meta(trajectory.frame_keys[0])["camera"])
    return Recorded(spec, camera, list(trajectory.actions), frames)


@pytest.fixture
def agents(redis_url: str, store: Store) -> Iterator[AgentClient]:
    with (
        TestClient(create_mapper(MapperSettings(redis_url=redis_url))) as mapper,
        TestClient(create_planner(PlannerSettings(redis_url=redis_url))) as planner,
    ):
        detector = _ground_truth_detector(store)

        def ports_for(kind: DetectorKind) -> AgentPorts:
            return SessionPorts(MapperClient(mapper), detector, NoScorer(), PlannerClient(planner))

        settings = OrchestratorSettings(redis_url=redis_url, max_agents=3)
        with TestClient(create_app(settings, agent_ports_for=ports_for)) as client:
            yield AgentClient(client)


def _open(agents: AgentClient, recorded: Recorded, **changes: Any) -> str:
    request = AgentRequest(
        goal=recorded.spec.goal,
        camera=recorded.camera,
        policy=Policy.NEAREST_FRONTIER,
        detector=DetectorKind.GROUND_TRUTH,
        seed=recorded.spec.seed,
        max_steps=STEPS,
    )
    return agents.open(request.model_copy(update=changes)).agent_id


def _send(agents: AgentClient, agent_id: str, recorded: Recorded, i: int, **parts: Any) -> Any:
    frame = recorded.frames[i]
    return agents.step(
        agent_id,
        parts.pop("step", i),
        parts.pop("pose", frame["pose"]),
        parts.pop("rgb", frame["rgb"]),
        parts.pop("depth", frame["depth"]),
        collided=frame["collided"],
        semantic=parts.pop("semantic", frame["semantic"]),
        instance_categories=frame["instance_categories"],
    )


def _code(exc: pytest.ExceptionInfo[ObjnavError]) -> tuple[int, str]:
    return exc.value.status, exc.value.code


def test_replayed_frames_give_the_episode_loops_actions(agents: AgentClient, recorded: Recorded) -> None:
    agent_id = _open(agents, recorded)
    answers = [_send(agents, agent_id, recorded, i) for i in range(len(recorded.frames))]
    assert [a.action.value for a in answers] == recorded.actions
    assert answers[0].decision is not None and answers[0].chosen_frontier is not None
    assert answers[-1].done and agents.info(agent_id).done
    live = agents.http.get(f"/viewer/episodes/{agent_id}/live").json()  # the viewer follows robots too
    assert live["step"] == len(answers) - 1 and live["last_action"] == recorded.actions[-1]
    assert live["decision"] is not None and len(live["path_xy_m"]) == len(answers)
    with pytest.raises(ObjnavError) as info:
        _send(agents, agent_id, recorded, len(recorded.frames) - 1, step=len(recorded.frames))
    assert _code(info) == (409, "AGENT_FINISHED")


def test_bad_steps_are_typed_and_leave_the_map_unchanged(
    agents: AgentClient, recorded: Recorded, store: Store
) -> None:
    agent_id = _open(agents, recorded)
    first = _send(agents, agent_id, recorded, 0)
    map_key = f"objnav:episode:{agent_id}:map"
    version = store.redis.hget(map_key, "version")
    frame = recorded.frames[1]
    bad: list[tuple[dict[str, Any], tuple[int, str]]] = [
        ({"rgb": frame["rgb"][:-8]}, (422, "ARRAY_SPEC_MISMATCH")),
        ({"depth": frame["depth"].astype(np.float64)}, (422, "ARRAY_SPEC_MISMATCH")),
        ({"depth": -frame["depth"] - 1.0}, (422, "ARRAY_SPEC_MISMATCH")),
        ({"rgb": ("rgb.png", b"not a png", "image/png")}, (400, "MALFORMED_ARRAY")),
        ({"rgb": ("rgb.jpg", b"\xff\xd8", "image/jpeg")}, (422, "BAD_STEP_BODY")),
        ({"step": 5}, (409, "STEP_OUT_OF_ORDER")),
        ({"pose": Pose(x_m=5.0, y_m=0.0, heading_rad=0.0)}, (422, "POSE_JUMP")),
        ({"pose": Pose(x_m=40.0, y_m=0.0, heading_rad=0.0)}, (422, "POSE_OFF_MAP")),
    ]
    for parts, expected in bad:
        with pytest.raises(ObjnavError) as info:
            _send(agents, agent_id, recorded, 1, **parts)
        assert _code(info) == expected, parts.keys()
        assert store.redis.hget(map_key, "version") == version
    nan_meta = b'{"step": 1, "pose": {"x_m": NaN, "y_m": 0, "heading_rad": 0}}'  # json.dumps(nan)
    response = agents.http.post(
        f"/v1/agents/{agent_id}/steps",
        files={
            "meta": ("meta.json", nan_meta, "application/json"),
            "rgb": array_part("rgb", frame["rgb"]),
            "depth": array_part("depth", frame["depth"]),
            "semantic": array_part("semantic", frame["semantic"]),
        },
    )
    assert response.status_code == 422 and response.json()["error"]["code"] == "VALIDATION_ERROR"
    assert agents.info(agent_id).next_step == 1 and store.redis.hget(map_key, "version") == version
    # The same step again (its answer was lost) gets the same answer, and the session goes on.
    assert _send(agents, agent_id, recorded, 0) == first
    assert _send(agents, agent_id, recorded, 1).action.value == recorded.actions[1]


def test_png_frames_are_read_as_rgb_and_millimetres(agents: AgentClient, recorded: Recorded) -> None:
    frame = recorded.frames[0]
    ok, rgb_png = cv2.imencode(".png", cv2.cvtColor(frame["rgb"], cv2.COLOR_RGB2BGR))
    depth_mm = np.round(frame["depth"] * 1000.0).astype(np.uint16)
    ok2, depth_png = cv2.imencode(".png", depth_mm)
    assert ok and ok2
    agent_id = _open(agents, recorded)
    answer = _send(
        agents,
        agent_id,
        recorded,
        0,
        rgb=png_part("rgb", rgb_png.tobytes()),
        depth=png_part("depth", depth_png.tobytes()),
    )
    assert answer.action.value == recorded.actions[0] and answer.detections > 0
    _, eight_bit = cv2.imencode(".png", (frame["depth"] * 40).astype(np.uint8))
    with pytest.raises(ObjnavError) as info:  # an 8-bit PNG is not depth in millimetres
        _send(agents, agent_id, recorded, 1, depth=png_part("depth", eight_bit.tobytes()))
    assert _code(info) == (422, "ARRAY_SPEC_MISMATCH")


def test_sessions_unknown_missing_parts_and_limits(agents: AgentClient, recorded: Recorded) -> None:
    with pytest.raises(ObjnavError) as info:
        _send(agents, "agent-0000000000000000", recorded, 0)
    assert _code(info) == (404, "AGENT_NOT_FOUND")
    with pytest.raises(ObjnavError) as info:
        _open(agents, recorded, goal="giraffe")
    assert _code(info) == (422, "UNKNOWN_GOAL")
    agent_id = _open(agents, recorded)
    with pytest.raises(ObjnavError) as info:  # ground truth needs the semantic part
        _send(agents, agent_id, recorded, 0, semantic=None)
    assert _code(info) == (422, "BAD_STEP_BODY")
    json_body = agents.http.post(f"/v1/agents/{agent_id}/steps", json={"step": 0})
    assert json_body.status_code == 415
    ids = [agent_id, _open(agents, recorded), _open(agents, recorded)]
    with pytest.raises(ObjnavError) as info:
        _open(agents, recorded)
    assert _code(info) == (429, "TOO_MANY_AGENTS")
    agents.close(ids[0])
    with pytest.raises(ObjnavError) as info:
        agents.info(ids[0])
    assert _code(info) == (404, "AGENT_NOT_FOUND")
    assert _open(agents, recorded).startswith("agent-")


class _Down:
    """Fake: a service that can be switched off (answers 503 UPSTREAM_UNAVAILABLE like a dead one)."""

    def __init__(self, real: Any, name: str) -> None:
        self.real, self.name, self.down = real, name, False

    def __getattr__(self, method: str) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            if self.down:
                raise UpstreamUnavailableError(self.name, "switched off by the test")
            return getattr(self.real, method)(*args, **kwargs)

        return call


def test_a_service_down_before_the_map_changes_nothing_after_it_fails_the_session(
    redis_url: str, store: Store, recorded: Recorded
) -> None:
    with (
        TestClient(create_mapper(MapperSettings(redis_url=redis_url))) as mapper_app,
        TestClient(create_planner(PlannerSettings(redis_url=redis_url))) as planner_app,
    ):
        mapper = _Down(MapperClient(mapper_app), "mapper")
        planner = _Down(PlannerClient(planner_app), "planner")
        detector = _ground_truth_detector(store)

        def ports_for(kind: DetectorKind) -> AgentPorts:
            return SessionPorts(mapper, detector, NoScorer(), planner)  # type: ignore[arg-type]

        app = create_app(OrchestratorSettings(redis_url=redis_url), agent_ports_for=ports_for)
        with TestClient(app) as client:
            agents = AgentClient(client)
            agent_id = _open(agents, recorded)
            _send(agents, agent_id, recorded, 0)
            version = store.redis.hget(f"objnav:episode:{agent_id}:map", "version")
            mapper.down = True
            with pytest.raises(ObjnavError) as info:
                _send(agents, agent_id, recorded, 1)
            assert (
                _code(info) == (503, "UPSTREAM_UNAVAILABLE") and info.value.details["agent_failed"] is False
            )
            assert store.redis.hget(f"objnav:episode:{agent_id}:map", "version") == version
            mapper.down = False
            assert _send(agents, agent_id, recorded, 1).action.value == recorded.actions[1]  # sent again
            planner.down = True
            with pytest.raises(ObjnavError) as info:
                _send(agents, agent_id, recorded, 2)
            assert info.value.status == 503 and info.value.details["agent_failed"] is True
            planner.down = False
            with pytest.raises(ObjnavError) as info:
                _send(agents, agent_id, recorded, 2)
            assert _code(info) == (409, "AGENT_FAILED")
            assert agents.info(agent_id).failed is not None
