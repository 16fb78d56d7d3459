"""The step pipeline (detection beside the mapper's integration) changes nothing the agent does."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import replace

import pytest

from objnav.contracts.detector import DetectResponse
from objnav.contracts.orchestrator import DetectorKind, EpisodeSpec, Policy
from services.orchestrator.episode import EpisodeRunner
from services.orchestrator.ports import DetectorPort
from services.orchestrator.wiring import Wired, local_ports


class _ThreadRecordingDetector:
    """The real detector; remembers which thread asked for each frame."""

    def __init__(self, inner: DetectorPort) -> None:
        self.inner = inner
        self.threads: list[str] = []

    def detect(self, frame_key: str) -> DetectResponse:
        self.threads.append(threading.current_thread().name)
        return self.inner.detect(frame_key)


@pytest.fixture(scope="module")
def wired() -> Iterator[Wired]:
    with local_ports(DetectorKind.GROUND_TRUTH) as w:
        yield w


@pytest.mark.parametrize("policy", [Policy.LLM_FRONTIER, Policy.NEAREST_FRONTIER])
def test_pipelining_leaves_a_seeded_episodes_actions_unchanged(wired: Wired, policy: Policy) -> None:
    spec = EpisodeSpec(
        scene="procgen:100000", goal="bed", policy=policy, detector=DetectorKind.GROUND_TRUTH,
        max_steps=30, seed=3,
    )
    sequential, reference = EpisodeRunner(wired.ports, pipeline=False).run(spec)
    recording = _ThreadRecordingDetector(wired.ports.detector)
    ports = replace(wired.ports, detector=recording)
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
    assert not [t for t in threading.enumerate() if t.name.startswith("episode-detect")]  # closed after
