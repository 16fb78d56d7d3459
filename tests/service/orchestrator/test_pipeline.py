"""The step pipeline (detection beside the mapper's integration) changes nothing the agent does."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import replace

import pytest

from objnav.contracts.common import Detection
from objnav.contracts.detector import DetectResponse
from objnav.contracts.mapper import DetectionsResponse
from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, Policy
from services.orchestrator.episode import EpisodeRunner
from services.orchestrator.ports import DetectorPort, MapperPort
from services.orchestrator.wiring import Wired, local_ports


class _ThreadRecordingDetector:
    """The real detector; remembers which thread asked for each frame."""

    def __init__(self, inner: DetectorPort) -> None:
        self.inner = inner
        self.threads: list[str] = []

    def detect(self, frame_key: str) -> DetectResponse:
        self.threads.append(threading.current_thread().name)
        return self.inner.detect(frame_key)


class _ThreadRecordingMapper:
    """The real mapper; remembers the thread and frame of each ``add_detections``."""

    def __init__(self, inner: MapperPort) -> None:
        self.inner = inner
        self.added: list[tuple[str, str]] = []

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)

    def add_detections(
        self, episode_id: str, frame_key: str, detections: list[Detection]
    ) -> DetectionsResponse:
        self.added.append((threading.current_thread().name, frame_key))
        return self.inner.add_detections(episode_id, frame_key, detections)


@pytest.fixture(scope="module")
def wired() -> Iterator[Wired]:
    with local_ports(DetectorKind.GROUND_TRUTH) as w:
        yield w


@pytest.mark.parametrize("policy", [Policy.LLM_FRONTIER, Policy.NEAREST_FRONTIER, Policy.LLM_VALUE])
def test_pipelining_leaves_a_seeded_episodes_actions_unchanged(wired: Wired, policy: Policy) -> None:
    spec = EpisodeSpec(
        scene="procgen:100000", goal="bed", policy=policy, detector=DetectorKind.GROUND_TRUTH,
        max_steps=30, seed=3,
    )
    sequential, reference = EpisodeRunner(wired.ports, pipeline=False).run(spec)
    recording = _ThreadRecordingDetector(wired.ports.detector)
    mapper = _ThreadRecordingMapper(wired.ports.mapper)
    ports = replace(wired.ports, detector=recording, mapper=mapper)
    pipelined, trajectory = EpisodeRunner(ports, pipeline=True).run(spec)
    assert sequential.failure_reason is None and pipelined.failure_reason is None
    assert len(trajectory.actions) == sequential.steps > 10
    assert trajectory.actions == reference.actions
    assert trajectory.poses == reference.poses
    assert trajectory.goals == reference.goals
    assert [d["chosen"] for d in trajectory.decisions if "chosen" in d] == [
        d["chosen"] for d in reference.decisions if "chosen" in d
    ]
    assert list(trajectory.detections.values()) == list(reference.detections.values())  # keys name episodes
    # The pipeline really ran: every detection but none of the loop's other calls on its thread.
    assert recording.threads and all(name.startswith("episode-detect") for name in recording.threads)
    # Frames without the goal sent their detections in the background, frames with it did not;
    # each frame with detections went to the mapper once.
    background = [frame for name, frame in mapper.added if name.startswith("episode-detect")]
    in_step = [frame for name, frame in mapper.added if not name.startswith("episode-detect")]
    assert background
    goal_frames = {
        key for key, dets in trajectory.detections.items() if any(d["category"] == "bed" for d in dets)
    }
    assert goal_frames <= set(in_step)
    assert set(background) | set(in_step) == set(trajectory.detections)
    assert len(mapper.added) == len(trajectory.detections)
    assert not [t for t in threading.enumerate() if t.name.startswith("episode-detect")]  # closed after
