"""The mapper's operations over an episode store: what the routes and the in-process client call.

Each operation validates its inputs, reads the frame it needs, runs the cores
and commits with an optimistic version check (retrying when another request
for the same episode won the race). Nothing is written unless everything
before the commit succeeded, so a rejected request leaves the state unchanged.
"""

from __future__ import annotations

import math
import random
import time

import numpy as np
import numpy.typing as npt

from objnav import keys
from objnav.contracts.common import Detection
from objnav.contracts.mapper import (
    DetectionsRequest,
    DetectionsResponse,
    ForgetObjectRequest,
    ForgetObjectResponse,
    FrontiersResponse,
    LocalisedDetection,
    MapperError,
    ObjectsResponse,
    ObservationRequest,
    ObservationResponse,
)
from objnav.errors import ConflictError, ObjnavError
from objnav.layout_map import CHANNELS, LayoutMap
from objnav.map_picture import encode_png
from objnav.masks import MaskProblem, mask_problem
from services.mapper.core.config import MapperConfig
from services.mapper.core.episode import (
    ContextQuery,
    ObservationRecord,
    add_observation,
    frontiers_response,
    last_pose,
    objects_response,
    observation_response,
)
from services.mapper.core.frontiers import find_frontiers, local_window
from services.mapper.core.objects import LocalisedCells, ObjectCells, forget_instance, integrate_detections
from services.mapper.core.render import render_map
from services.mapper.inputs import FrameStore, frame_camera, frame_pose, read_depth
from services.mapper.state import Episodes

WITHOUT_COLLISION = ("obstacle", "explored")
CONFLICT_BACKOFF_S = 0.002
"""Random wait (times the attempt) before redoing an observation another writer beat."""


def episode_not_found(episode_id: str) -> ObjnavError:
    return ObjnavError(
        MapperError.EPISODE_NOT_FOUND,
        f"episode {episode_id!r} has no map (no observation integrated yet, or it expired)",
        episode_id=episode_id,
    )


class Mapper:
    """Mapper operations over ``episodes`` (Redis or memory), reading frames from ``frames``."""

    def __init__(self, episodes: Episodes, frames: FrameStore, config: MapperConfig, attempts: int = 8):
        self.episodes = episodes
        self.frames = frames
        self.config = config
        self.attempts = attempts

    # -- observations ---------------------------------------------------------
    def integrate(self, episode_id: str, request: ObservationRequest) -> ObservationResponse:
        keys.check_id(episode_id, "episode id")
        frame_key = keys.frame(keys.frame_id_of(request.frame_key))
        camera = frame_camera(self.frames.get_frame_meta(frame_key), request.camera, frame_key)
        depth_m = read_depth(self.frames, frame_key)
        for attempt in range(self.attempts):
            version, stored = self.episodes.load_map(episode_id, for_update=True)
            layout = stored if stored is not None else LayoutMap.empty(self.config.geometry)
            result, record = add_observation(
                layout,
                episode_id,
                frame_key,
                depth_m,
                request.pose,
                camera,
                self.config,
                collided=request.collided,
                teleport=request.teleport,
            )
            channels = CHANNELS if request.collided or stored is None else WITHOUT_COLLISION
            try:
                new_version = self.episodes.commit_observation(episode_id, version, layout, channels, record)
            except ConflictError:  # another writer won: redo on its map, after a short random wait
                time.sleep(random.uniform(0, CONFLICT_BACKOFF_S * (attempt + 1)))
                continue
            return observation_response(episode_id, new_version, layout, result, record)
        raise ConflictError(f"episode {episode_id}: gave up after {self.attempts} concurrent updates")

    def _map(self, episode_id: str) -> tuple[int, LayoutMap]:
        keys.check_id(episode_id, "episode id")
        version, layout = self.episodes.load_map(episode_id)
        if layout is None:
            raise episode_not_found(episode_id)
        return version, layout

    # -- frontiers ------------------------------------------------------------
    def frontiers(
        self, episode_id: str, context: bool = False, goal: str | None = None, beyond_range: bool = False
    ) -> FrontiersResponse:
        """``context``: add each frontier's weighted views and region, and the regions' objects.
        ``beyond_range``: the nearest frontiers beyond the thesis's 5 m instead."""
        version, layout = self._map(episode_id)
        records = self.episodes.observations(episode_id)
        query = ContextQuery(self.episodes.load_objects(episode_id)[0], goal) if context else None
        return frontiers_response(episode_id, version, layout, records, self.config, query, beyond_range)

    # -- goal localisation ------------------------------------------------------
    def add_detections(self, episode_id: str, request: DetectionsRequest) -> DetectionsResponse:
        self._map(episode_id)  # 404 before anything else for an unknown episode
        frame_key = keys.frame(keys.frame_id_of(request.frame_key))
        meta = self.frames.get_frame_meta(frame_key)
        record = self._record_of(episode_id, frame_key)
        same_episode = meta.get("episode_id") in (
            None,
            episode_id,
        )  # a meta pose is in its own episode's frame
        pose = (
            request.pose or (record.pose if record else None) or (frame_pose(meta) if same_episode else None)
        )
        if pose is None:
            raise ObjnavError(
                MapperError.FRAME_NOT_INTEGRATED,
                f"no pose for frame {frame_key!r}: integrate it first or send `pose`",
                frame_key=frame_key,
            )
        camera = record.camera if record else frame_camera(meta, None, frame_key)
        depth_m = read_depth(self.frames, frame_key)
        _check_detections(request.detections, depth_m.shape)

        def update(objects: dict[str, ObjectCells], frames: list[str]) -> tuple[DetectionsResponse, set[str]]:
            if frame_key not in frames:
                frames.append(frame_key)
            landed: list[LocalisedCells] = []
            frame = frames.index(frame_key)
            added, skipped = integrate_detections(
                objects, depth_m, request.detections, pose, camera, frame, self.config, landed
            )
            response = DetectionsResponse(
                episode_id=episode_id,
                frame_key=frame_key,
                cells_added=added,
                skipped=skipped,
                localised=[LocalisedDetection(**vars(item)) for item in landed],
            )
            return response, set(added)

        return self.episodes.update_objects(episode_id, update)

    def _record_of(self, episode_id: str, frame_key: str) -> ObservationRecord | None:
        for record in reversed(self.episodes.observations(episode_id)):
            if record.frame_key == frame_key:
                return record
        return None

    def forget_object(self, episode_id: str, request: ForgetObjectRequest) -> ForgetObjectResponse:
        """Drop one localised instance (a goal that vanished on approach): all its cells."""
        self._map(episode_id)
        geo = self.config.geometry

        def update(objects: dict[str, ObjectCells], frames: list[str]) -> tuple[int, set[str]]:
            seen = objects.get(request.category)
            removed = forget_instance(seen, request.cell, geo) if seen is not None else 0
            if removed == 0:
                raise ObjnavError(
                    MapperError.INSTANCE_NOT_FOUND,
                    f"no localised {request.category!r} instance holds cell {list(request.cell)}",
                    category=request.category,
                    cell=list(request.cell),
                )
            return removed, {request.category}

        removed = self.episodes.update_objects(episode_id, update)
        return ForgetObjectResponse(episode_id=episode_id, category=request.category, cells_removed=removed)

    def objects(
        self, episode_id: str, category: str | None = None, outline_of: str | None = None
    ) -> ObjectsResponse:
        _, layout = self._map(episode_id)
        objects, frames = self.episodes.load_objects(episode_id)
        return objects_response(episode_id, layout, objects, frames, category, outline_of)

    # -- the map itself -------------------------------------------------------
    def map_array(self, episode_id: str) -> tuple[int, npt.NDArray[np.uint8]]:
        """(version, array of shape (3, S, S) uint8: obstacle, explored, collision)."""
        version, layout = self._map(episode_id)
        stacked = np.stack([getattr(layout, name) for name in CHANNELS]).astype(np.uint8)
        return version, stacked

    def map_png(self, episode_id: str, views: int = 4, full: bool = False, scale: int = 1) -> bytes:
        _, layout = self._map(episode_id)
        pose = last_pose(layout)
        geo = layout.geometry
        agent_cell = geo.cell_of(pose.x_m, pose.y_m) if pose else geo.origin_cell
        chains = find_frontiers(layout, agent_cell, self.config)
        records = self.episodes.observations(episode_id)[-views:] if views else []
        objects, _ = self.episodes.load_objects(episode_id)
        cells = [np.fromiter(o.confidence, np.int64) for o in objects.values()]
        local = min(self.config.local_size_cells, geo.size_cells)
        window = None if full else (*local_window(geo.size_cells, local, agent_cell), local)
        image = render_map(
            layout,
            pose,
            chains,
            [r.view() for r in records],
            view_range_m=self.config.vision_range_m,
            object_cells=np.concatenate(cells) if cells else None,
            window=window,
            scale=scale,
        )
        return encode_png(image)

    def delete(self, episode_id: str) -> bool:
        keys.check_id(episode_id, "episode id")
        return self.episodes.delete(episode_id)


MASK_ERRORS = {
    MaskProblem.SIZE_MISMATCH: MapperError.MASK_SIZE_MISMATCH,
    MaskProblem.COUNTS_MISMATCH: MapperError.MASK_COUNTS_MISMATCH,
    MaskProblem.EMPTY: MapperError.MASK_EMPTY,
}


def _check_detections(detections: list[Detection], shape: tuple[int, ...]) -> None:
    """Every box inside the image and every mask the frame's size: a typed 422 otherwise."""
    height, width = shape[:2]
    for i, det in enumerate(detections):
        if det.mask is not None:
            problem = mask_problem(det.mask, height, width)
            if problem is not None:
                raise ObjnavError(
                    MASK_ERRORS[problem[0]], f"detection {i} ({det.category}): {problem[1]}", index=i
                )
        x1, y1, x2, y2 = det.box_xyxy_px
        finite = all(math.isfinite(v) for v in (x1, y1, x2, y2))
        if not finite or x2 <= x1 or y2 <= y1 or x2 <= 0 or y2 <= 0 or x1 >= width or y1 >= height:
            raise ObjnavError(
                MapperError.BAD_DETECTION,
                f"detection {i} ({det.category}): box {list(det.box_xyxy_px)} is empty or outside "
                f"the {width}x{height} image",
                index=i,
            )
