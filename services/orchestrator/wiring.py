"""Build the loop's ports: HTTP clients to running services, or every core in process.

``http_ports`` talks to the services named in the orchestrator's settings (one
``httpx.Client`` per service, with the configured timeout). ``local_ports`` builds the
in-process clients around one shared :class:`~objnav.memory_store.MemoryStore` (no HTTP,
no Redis): the baseline of the service-path benchmark and a fast path for tests.

The ground-truth detector needs only the frame's semantic mask and meta, so with
``--detector ground-truth`` it runs in the orchestrator's process over the shared store,
whichever mode the rest runs in.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import Any

import httpx

from objnav.clients.base import auth_headers
from objnav.clients.detector import DetectorClient
from objnav.clients.mapper import MapperClient
from objnav.clients.planner import PlannerClient
from objnav.clients.scorer import ScorerClient
from objnav.contracts.detector import DetectResponse
from objnav.contracts.orchestrator import DetectorKind
from objnav.contracts.scorer import ScoreDescriptionsRequest, ScoreResponse
from objnav.memory_store import MemoryStore
from objnav.native import preload_before_egl
from objnav.store import Store, connect
from services.orchestrator.agent import AgentPorts
from services.orchestrator.ports import DetectorPort, MapperPort, PlannerPort, Ports, ScorerPort, SimPort
from services.orchestrator.retry import Caller
from services.orchestrator.settings import OrchestratorSettings


@dataclass
class Wired:
    ports: Ports
    store: Store | MemoryStore
    """Where frames and maps live (for pictures and live state)."""
    mode: str
    caller: Caller = field(default_factory=Caller)
    """Retries of service calls (the HTTP ports: the settings' retry window)."""


def caller_of(settings: OrchestratorSettings) -> Caller:
    return Caller(settings.retry_window_s, settings.retry_first_backoff_s, settings.retry_max_backoff_s)


def _ground_truth_detector(frames: Any) -> DetectorPort:
    from services.detector.local import LocalDetectorClient
    from services.detector.settings import BackendKind, DetectorSettings

    settings = DetectorSettings(backend=BackendKind.GROUND_TRUTH)
    return LocalDetectorClient.from_settings(settings, frames)


@contextmanager
def http_ports(settings: OrchestratorSettings, detector: DetectorKind) -> Iterator[Wired]:
    from objnav.clients.sim import SimClient

    with ExitStack() as stack:
        timeout = httpx.Timeout(settings.request_timeout_s, connect=min(5.0, settings.request_timeout_s))

        def http(url: str) -> httpx.Client:
            return stack.enter_context(
                httpx.Client(base_url=url, timeout=timeout, headers=auth_headers(settings.api_token))
            )

        redis = connect(settings.redis_url, settings.redis_timeout_s)
        stack.callback(redis.close)
        store = Store(redis, settings.episode_ttl_s)
        detector_port: DetectorPort = (
            _ground_truth_detector(store)
            if detector == DetectorKind.GROUND_TRUTH
            else DetectorClient(http(settings.detector_url))
        )
        ports = Ports(
            sim=SimClient(http(settings.sim_url)),
            mapper=MapperClient(http(settings.mapper_url)),
            detector=detector_port,
            scorer=ScorerClient(http(settings.scorer_url)),
            planner=PlannerClient(http(settings.planner_url)),
        )
        yield Wired(ports, store, "http", caller_of(settings))


@contextmanager
def agent_ports(
    settings: OrchestratorSettings, store: Store
) -> Iterator[Callable[[DetectorKind], AgentPorts]]:
    """The services a robot session steps through (HTTP clients, shared by every session), by
    detector kind: the detector service, or the ground-truth detector over ``store``."""
    with ExitStack() as stack:
        timeout = httpx.Timeout(settings.request_timeout_s, connect=min(5.0, settings.request_timeout_s))

        def http(url: str) -> httpx.Client:
            return stack.enter_context(httpx.Client(base_url=url, timeout=timeout))

        detectors: dict[DetectorKind, DetectorPort] = {
            DetectorKind.YOLO: DetectorClient(http(settings.detector_url)),
            DetectorKind.GROUND_TRUTH: _LazyGroundTruth(store),
        }
        mapper = MapperClient(http(settings.mapper_url))
        scorer = ScorerClient(http(settings.scorer_url))
        planner = PlannerClient(http(settings.planner_url))

        def ports_for(detector: DetectorKind) -> AgentPorts:
            return SessionPorts(mapper, detectors[detector], scorer, planner)

        yield ports_for


@dataclass
class SessionPorts:
    mapper: MapperPort
    detector: DetectorPort
    scorer: ScorerPort
    planner: PlannerPort


class _LazyGroundTruth:
    """The ground-truth detector, built at its first frame (most robot sessions never use it)."""

    def __init__(self, store: Store) -> None:
        self.store = store
        self._detector: DetectorPort | None = None
        self._lock = threading.Lock()

    def detect(self, frame_key: str) -> DetectResponse:
        with self._lock:
            if self._detector is None:
                self._detector = _ground_truth_detector(self.store)
        return self._detector.detect(frame_key)


@contextmanager
def sim_only(settings: OrchestratorSettings, in_process: bool) -> Iterator[SimPort]:
    """Just the simulator (what queueing a run needs to know which goals each scene holds)."""
    if in_process:
        from services.sim.local import LocalSimClient
        from services.sim.settings import SimSettings

        sim = LocalSimClient(SimSettings())
        try:
            yield sim
        finally:
            close = getattr(sim, "close", None)
            if close is not None:
                close()
        return
    from objnav.clients.sim import SimClient

    headers = auth_headers(settings.api_token)
    with httpx.Client(base_url=settings.sim_url, timeout=settings.request_timeout_s, headers=headers) as http:
        yield SimClient(http)


class LazyLocalScorer:
    """The in-process scorer, loaded on the first request: a worker that only runs policies
    without language (nearest-frontier, random-*) never loads the language models."""

    def __init__(self) -> None:
        self._scorer: Any = None
        self._lock = threading.Lock()

    def score_descriptions(self, request: ScoreDescriptionsRequest) -> ScoreResponse:
        with self._lock:
            if self._scorer is None:
                from services.scorer.local import LocalScorer
                from services.scorer.settings import ScorerSettings

                self._scorer = LocalScorer(ScorerSettings())
        response: ScoreResponse = self._scorer.score_descriptions(request)
        return response


@contextmanager
def local_ports(detector: DetectorKind) -> Iterator[Wired]:
    """Every core in this process, sharing one in-memory store. Loads the detector now (seconds)
    and the language models at the first scoring request."""
    from services.detector.local import LocalDetectorClient
    from services.detector.settings import DetectorSettings
    from services.mapper.local import LocalMapper
    from services.orchestrator.runtimes import worker_imports_torch
    from services.planner.local import LocalPlannerClient
    from services.sim.local import LocalSimClient
    from services.sim.settings import SimSettings

    if worker_imports_torch(detector):
        preload_before_egl()  # the sim's EGL renderer and torch share this process
    store = MemoryStore()
    sim = LocalSimClient(SimSettings(), store)  # type: ignore[arg-type]
    mapper = LocalMapper(store)
    detector_port: DetectorPort = (
        _ground_truth_detector(store)
        if detector == DetectorKind.GROUND_TRUTH
        else LocalDetectorClient.from_settings(DetectorSettings(), store)
    )
    ports = Ports(
        sim=sim,
        mapper=mapper,
        detector=detector_port,
        scorer=LazyLocalScorer(),
        planner=LocalPlannerClient(map_source=lambda episode_id: (mapper.layout_map(episode_id), None)),
    )
    try:
        yield Wired(ports, store, "in-process")
    finally:
        close = getattr(sim, "close", None)
        if close is not None:
            close()
