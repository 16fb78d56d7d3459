"""HTTP client of the mapper service; the in-process twin is ``services.mapper.local.LocalMapper``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from objnav.clients.base import ServiceClient
from objnav.contracts.common import Camera, Detection, Pose
from objnav.contracts.mapper import (
    MAP_CHANNELS_ORDER,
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
from objnav.encoding import ArraySpec, decode_array
from objnav.layout_map import LayoutMap


def layout_from_array(stacked: npt.NDArray[np.generic]) -> LayoutMap:
    """A :class:`LayoutMap` from the (3, S, S) array of ``GET map``."""
    ArraySpec("uint8", (len(MAP_CHANNELS_ORDER), None, None)).check(stacked, "map")
    layout = LayoutMap.empty()
    if stacked.shape[1:] != layout.obstacle.shape:
        raise ValueError(f"map is {stacked.shape[1:]}, expected {layout.obstacle.shape}")
    for i, name in enumerate(MAP_CHANNELS_ORDER):
        setattr(layout, name, stacked[i].astype(bool))
    return layout


class MapperClient(ServiceClient):
    service = "mapper"

    @staticmethod
    def _base(episode_id: str) -> str:
        return f"/v1/episodes/{episode_id}"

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
        return self.post_model(f"{self._base(episode_id)}/observations", body, ObservationResponse)

    def frontiers(
        self, episode_id: str, *, context: bool = False, goal: str | None = None, beyond_range: bool = False
    ) -> FrontiersResponse:
        """``context``: each frontier's weighted views and region, and the regions' objects.
        ``beyond_range``: the nearest frontiers beyond the frontier range instead."""
        params: dict[str, str] = {"context": "true"} if context else {}
        if goal is not None:
            params["goal"] = goal
        if beyond_range:
            params["beyond_range"] = "true"
        return self.get_model(f"{self._base(episode_id)}/frontiers", FrontiersResponse, params=params)

    def add_detections(
        self, episode_id: str, frame_key: str, detections: Sequence[Detection], pose: Pose | None = None
    ) -> DetectionsResponse:
        body = DetectionsRequest(frame_key=frame_key, detections=list(detections), pose=pose)
        return self.post_model(f"{self._base(episode_id)}/detections", body, DetectionsResponse)

    def objects(
        self, episode_id: str, category: str | None = None, outline_of: str | None = None
    ) -> ObjectsResponse:
        given = {"category": category, "outline_of": outline_of}
        params = {k: v for k, v in given.items() if v is not None} or None
        return self.get_model(f"{self._base(episode_id)}/objects", ObjectsResponse, params=params)

    def forget_object(self, episode_id: str, category: str, cell: tuple[int, int]) -> ForgetObjectResponse:
        body = ForgetObjectRequest(category=category, cell=cell)
        return self.post_model(f"{self._base(episode_id)}/objects/forget", body, ForgetObjectResponse)

    def nearest_object(self, episode_id: str, category: str) -> ObjectInstance | None:
        return self.objects(episode_id, category).nearest(category)

    def map_array(self, episode_id: str) -> npt.NDArray[np.uint8]:
        """(3, S, S) uint8: obstacle, explored, collision."""
        response = self.request("GET", f"{self._base(episode_id)}/map")
        stacked = decode_array(response.content, ArraySpec("uint8", (3, None, None)), name="map")
        return np.asarray(stacked, np.uint8)

    def layout_map(self, episode_id: str) -> LayoutMap:
        return layout_from_array(self.map_array(episode_id))

    def map_png(self, episode_id: str, *, full: bool = False, scale: int = 1) -> bytes:
        params = {"full": str(full).lower(), "scale": scale}
        return self.request("GET", f"{self._base(episode_id)}/map.png", params=params).content

    def delete_episode(self, episode_id: str) -> None:
        self.request("DELETE", self._base(episode_id))
