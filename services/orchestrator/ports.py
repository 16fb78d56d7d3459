"""What the episode loop needs of each service: the methods both client kinds provide.

The HTTP clients (``objnav.clients.*``) and the in-process clients
(``services.<svc>.local``) both satisfy these protocols, so the loop runs unchanged
against real servers, in-process apps, or the cores directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from objnav.contracts.common import Action, Detection, Pose
from objnav.contracts.detector import DetectResponse
from objnav.contracts.mapper import (
    DetectionsResponse,
    ForgetObjectResponse,
    FrontiersResponse,
    ObjectsResponse,
    ObservationResponse,
)
from objnav.contracts.planner import PlanRequest, PlanResponse
from objnav.contracts.scorer import ScoreDescriptionsRequest, ScoreResponse
from objnav.contracts.sim import ConvertedEpisode, EpisodeMetrics, EpisodeStep, SceneInfo, ScenePose
from objnav.layout_map import LayoutMap


class SimPort(Protocol):
    def create_episode(
        self, scene: str, goal: str, episode_index: int = 0, *, start_scene: ScenePose | None = None
    ) -> EpisodeStep:
        """``start_scene``: an explicit start (scene frame); None: the sim draws it from the index."""
        ...

    def act(self, episode_id: str, action: Action, step: int | None = None) -> EpisodeStep: ...
    def metrics(self, episode_id: str) -> EpisodeMetrics: ...
    def topdown_png(self, episode_id: str) -> bytes: ...
    def scene(self, scene: str) -> SceneInfo: ...
    def convert_habitat_episode(self, episode: Any, where: str) -> ConvertedEpisode:
        """One Habitat ObjectNav episode in the scene frame (typed errors naming ``where``)."""
        ...


class MapperPort(Protocol):
    def integrate(
        self, episode_id: str, frame_key: str, pose: Pose, *, collided: bool = False, teleport: bool = False
    ) -> ObservationResponse: ...
    def frontiers(
        self, episode_id: str, *, context: bool = False, goal: str | None = None, beyond_range: bool = False
    ) -> FrontiersResponse: ...
    def add_detections(
        self, episode_id: str, frame_key: str, detections: Sequence[Detection]
    ) -> DetectionsResponse: ...
    def objects(
        self, episode_id: str, category: str | None = None, outline_of: str | None = None
    ) -> ObjectsResponse:
        """Seen instances (of ``category``, or all); those of ``outline_of`` carry their outline cells."""
        ...

    def forget_object(self, episode_id: str, category: str, cell: tuple[int, int]) -> ForgetObjectResponse:
        """Drop one localised instance (a goal that vanished on approach)."""
        ...

    def layout_map(self, episode_id: str) -> LayoutMap: ...


class DetectorPort(Protocol):
    def detect(self, frame_key: str) -> DetectResponse: ...


class ScorerPort(Protocol):
    def score_descriptions(self, request: ScoreDescriptionsRequest) -> ScoreResponse: ...


class PlannerPort(Protocol):
    def plan(self, request: PlanRequest) -> PlanResponse: ...


@dataclass
class Ports:
    sim: SimPort
    mapper: MapperPort
    detector: DetectorPort
    scorer: ScorerPort
    planner: PlannerPort
