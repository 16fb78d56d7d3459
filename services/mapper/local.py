"""The in-process mapper client: the methods and return types of ``MapperClient``, state in memory.

Frames are read from a store (``objnav.store.Store`` or ``objnav.memory_store.MemoryStore``),
so a local sim can hand frames over without Redis; the episode's map, observations and
objects stay in this object (nothing is encoded). Thread-safe (one lock).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from objnav.clients.mapper import layout_from_array
from objnav.contracts.common import Camera, Detection, Pose
from objnav.contracts.mapper import (
    DetectionsRequest,
    DetectionsResponse,
    ForgetObjectRequest,
    ForgetObjectResponse,
    FrontiersResponse,
    ObjectInstance,
    ObjectsResponse,
    ObservationRequest,
    ObservationResponse,
)
from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig
from services.mapper.inputs import FrameStore
from services.mapper.operations import Mapper
from services.mapper.state import MemoryEpisodes


class LocalMapper:
    def __init__(self, frames: FrameStore, config: MapperConfig | None = None, png_views: int = 4) -> None:
        self.mapper = Mapper(MemoryEpisodes(), frames, config or MapperConfig())
        self.png_views = png_views
        self._lock = threading.Lock()

    def integrate(
        self,
        episode_id: str,
        frame_key: str,
        pose: Pose,
        *,
        collided: bool = False,
        teleport: bool = False,
        camera: Camera | None = None,
    ) -> ObservationResponse:
        body = ObservationRequest(
            frame_key=frame_key, pose=pose, collided=collided, teleport=teleport, camera=camera
        )
        with self._lock:
            return self.mapper.integrate(episode_id, body)

    def frontiers(
        self, episode_id: str, *, context: bool = False, goal: str | None = None, beyond_range: bool = False
    ) -> FrontiersResponse:
        with self._lock:
            return self.mapper.frontiers(episode_id, context=context, goal=goal, beyond_range=beyond_range)

    def add_detections(
        self, episode_id: str, frame_key: str, detections: Sequence[Detection], pose: Pose | None = None
    ) -> DetectionsResponse:
        body = DetectionsRequest(frame_key=frame_key, detections=list(detections), pose=pose)
        with self._lock:
            return self.mapper.add_detections(episode_id, body)

    def objects(
        self, episode_id: str, category: str | None = None, outline_of: str | None = None
    ) -> ObjectsResponse:
        with self._lock:
            return self.mapper.objects(episode_id, category, outline_of)

    def forget_object(self, episode_id: str, category: str, cell: tuple[int, int]) -> ForgetObjectResponse:
        with self._lock:
            return self.mapper.forget_object(episode_id, ForgetObjectRequest(category=category, cell=cell))

    def nearest_object(self, episode_id: str, category: str) -> ObjectInstance | None:
        return self.objects(episode_id, category).nearest(category)

    def map_array(self, episode_id: str) -> npt.NDArray[np.uint8]:
        with self._lock:
            return self.mapper.map_array(episode_id)[1]

    def layout_map(self, episode_id: str) -> LayoutMap:
        return layout_from_array(self.map_array(episode_id))

    def map_png(self, episode_id: str, *, full: bool = False, scale: int = 1) -> bytes:
        with self._lock:
            return self.mapper.map_png(episode_id, self.png_views, full, scale)

    def delete_episode(self, episode_id: str) -> None:
        with self._lock:
            self.mapper.delete(episode_id)
