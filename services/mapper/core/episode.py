"""One episode's mapping state and the operations the API exposes (pure: no HTTP, no Redis).

The HTTP app and the in-process client both call these functions, so they
answer with the same models for the same inputs.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from objnav.contracts.common import Camera, Pose
from objnav.contracts.mapper import (
    Frontier,
    FrontiersResponse,
    FrontierView,
    ObjectInstance,
    ObjectsResponse,
    ObservationResponse,
    Region,
)
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig
from services.mapper.core.context import View, associate, cast_rays, view_weights
from services.mapper.core.frontiers import find_frontiers, local_window
from services.mapper.core.layout import Integration, check_pose, integrate_observation
from services.mapper.core.objects import ObjectCells, instances
from services.mapper.core.regions import Regions, region_near, segment_regions

RAY_UNIT_M = 0.01
"""Stored rays are whole centimetres (uint16): 320 bytes per observation at 160 rays."""


@dataclass(frozen=True)
class ObservationRecord:
    """What the episode keeps of one observation (the frame itself stays in the frame store)."""

    index: int
    frame_key: str
    pose: Pose
    camera: Camera
    collided: bool
    teleport: bool
    rays_m: np.ndarray

    def view(self) -> View:
        return View(
            self.pose.x_m,
            self.pose.y_m,
            self.pose.heading_rad,
            math.radians(self.camera.hfov_deg),
            self.rays_m,
        )

    def to_json(self) -> dict[str, Any]:
        rays_cm = np.clip(np.rint(self.rays_m / RAY_UNIT_M), 0, 65535).astype("<u2")
        return {
            "index": self.index,
            "frame_key": self.frame_key,
            "pose": self.pose.model_dump(),
            "camera": self.camera.model_dump(),
            "collided": self.collided,
            "teleport": self.teleport,
            "rays_cm": base64.b64encode(rays_cm.tobytes()).decode(),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ObservationRecord:
        rays = np.frombuffer(base64.b64decode(data["rays_cm"]), "<u2").astype(np.float32) * RAY_UNIT_M
        return cls(
            index=int(data["index"]),
            frame_key=str(data["frame_key"]),
            # written by to_json from validated models: construct without re-validating (200 per query)
            pose=Pose.model_construct(**data["pose"]),
            camera=Camera.model_construct(**data["camera"]),
            collided=bool(data["collided"]),
            teleport=bool(data["teleport"]),
            rays_m=rays,
        )


def last_pose(layout: LayoutMap) -> Pose | None:
    pose = layout.meta.get("pose")
    return Pose.model_validate(pose) if pose else None


def observation_count(layout: LayoutMap) -> int:
    return int(layout.meta.get("observations", 0))


def add_observation(
    layout: LayoutMap,
    episode_id: str,
    frame_key: str,
    depth_m: np.ndarray,
    pose: Pose,
    camera: Camera,
    config: MapperConfig,
    *,
    collided: bool = False,
    teleport: bool = False,
) -> tuple[Integration, ObservationRecord]:
    """Integrate one observation into ``layout`` (in place) and describe it for the context.

    All checks (pose jump, pose on the map, depth dtype/shape) run before anything changes.
    """
    check_pose(pose, last_pose(layout), teleport, config)
    result = integrate_observation(layout, depth_m, pose, camera, config, collided=collided)
    rays = cast_rays(
        layout.obstacle,
        layout.geometry,
        pose.x_m,
        pose.y_m,
        pose.heading_rad,
        math.radians(camera.hfov_deg),
        config,
    )
    index = observation_count(layout)
    layout.meta.update(episode_id=episode_id, observations=index + 1, pose=pose.model_dump())
    record = ObservationRecord(index, frame_key, pose, camera, collided, teleport, rays)
    return result, record


def observation_response(
    episode_id: str, version: int, layout: LayoutMap, result: Integration, record: ObservationRecord
) -> ObservationResponse:
    return ObservationResponse(
        episode_id=episode_id,
        observation_index=record.index,
        map_version=version,
        agent_cell=result.agent_cell,
        mapped_points=result.mapped_points,
        new_obstacle_cells=result.new_obstacle_cells,
        new_explored_cells=result.new_explored_cells,
        explored_cells=int(np.count_nonzero(layout.explored)),
        invalid_depth_px=result.invalid_depth_px,
        collision_cells=result.collision_cells,
    )


@dataclass(frozen=True)
class ContextQuery:
    """What ``?context=true`` adds: the episode's localised objects and, optionally, the goal."""

    objects: dict[str, ObjectCells]
    goal: str | None = None


def frontiers_response(
    episode_id: str,
    version: int,
    layout: LayoutMap,
    records: Sequence[ObservationRecord],
    config: MapperConfig,
    context: ContextQuery | None = None,
    beyond_range: bool = False,
) -> FrontiersResponse:
    """Frontiers around the last pose, each with the frames that describe it.

    ``beyond_range``: the nearest of the frontiers left out for being too far instead
    (:func:`~services.mapper.core.frontiers.find_frontiers`).

    With ``context``, each frontier also gets the views a value map reads it from and the
    region it opens from, and the response lists those regions with their objects.
    """
    pose = last_pose(layout)
    if pose is None:  # a map is only ever stored with a pose; keep the core total anyway
        pose = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    geo = layout.geometry
    agent_cell = geo.cell_of(pose.x_m, pose.y_m)
    chains = find_frontiers(layout, agent_cell, config, beyond_range=beyond_range)
    views = [r.view() for r in records]
    attached = associate(chains, views, config)
    local = min(config.local_size_cells, geo.size_cells)
    weighted = view_weights(chains, views, config) if context else None
    regions = (
        segment_regions(layout.explored, layout.obstacle | layout.collision, geo.cell_size_m)
        if context
        else None
    )
    region_ids = [region_near(regions.labels, c.rows, c.cols) for c in chains] if regions else None
    frontiers = []
    for index, (chain, picks) in enumerate(zip(chains, attached, strict=True)):
        x_m, y_m = geo.xy_of(*chain.cell)
        centroid_x_m, centroid_y_m = geo.xy_of(*chain.centroid)
        frontiers.append(
            Frontier(
                id=f"r{chain.cell[0]}c{chain.cell[1]}",
                rank=chain.rank,
                cell=chain.cell,
                x_m=round(x_m, 4),
                y_m=round(y_m, 4),
                centroid_cell=(round(chain.centroid[0], 2), round(chain.centroid[1], 2)),
                centroid_xy_m=(round(centroid_x_m, 4), round(centroid_y_m, 4)),
                size_cells=chain.size_cells,
                distance_m=round(chain.distance_m, 4),
                utility=chain.utility,
                cells=list(zip(chain.rows.tolist(), chain.cols.tolist(), strict=True)),
                observation_keys=[records[i].frame_key for i in picks],
                observation_indices=[records[i].index for i in picks],
                views=[
                    FrontierView(frame_key=records[i].frame_key, observation_index=records[i].index, weight=w)
                    for i, w in (weighted[index] if weighted else [])
                ],
                region_id=region_ids[index] if region_ids else None,
            )
        )
    described = (
        describe_regions(regions, {r for r in region_ids or [] if r is not None}, records, context, geo)
        if context and regions
        else []
    )
    return FrontiersResponse(
        episode_id=episode_id,
        map_version=version,
        agent_cell=agent_cell,
        window_origin_cell=local_window(geo.size_cells, local, agent_cell),
        window_size_cells=local,
        observations=len(records),
        frontiers=frontiers,
        regions=described,
    )


def describe_regions(
    regions: Regions,
    wanted: set[int],
    records: Sequence[ObservationRecord],
    context: ContextQuery,
    geo: MapGeometry,
) -> list[Region]:
    """The wanted regions with their areas, object instances and the observations taken inside."""
    inside: dict[int, int] = dict.fromkeys(wanted, 0)
    for record in records:
        row, col = geo.cell_of(record.pose.x_m, record.pose.y_m)
        if geo.contains(row, col):
            label = int(regions.object_labels[row, col])
            if label in inside:
                inside[label] += 1
    words: dict[int, list[str]] = {r: [] for r in wanted}
    goal_in: set[int] = set()
    for name in sorted(context.objects):
        for inst in instances(name, context.objects[name], (0.0, 0.0), geo):
            label = int(regions.object_labels[round(inst.centroid[0]), round(inst.centroid[1])])
            if label == 0:
                label = int(regions.object_labels[inst.nearest_cell])
            if label in words:
                words[label].append(name)
                if name == context.goal:
                    goal_in.add(label)
    return [
        Region(
            id=r,
            area_m2=round(regions.areas_m2.get(r, 0.0), 3),
            objects=words[r],
            observations=inside[r],
            goal_seen=r in goal_in,
        )
        for r in sorted(wanted)
    ]


def objects_response(
    episode_id: str,
    layout: LayoutMap,
    objects: dict[str, ObjectCells],
    frame_keys: Sequence[str],
    category: str | None = None,
    outline_of: str | None = None,
) -> ObjectsResponse:
    pose = last_pose(layout) or Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
    geo = layout.geometry
    out: dict[str, list[ObjectInstance]] = {}
    for name in sorted(objects):
        if category is not None and name != category:
            continue
        found = instances(name, objects[name], (pose.x_m, pose.y_m), geo, outline=name == outline_of)
        out[name] = [
            ObjectInstance(
                category=name,
                cells=inst.cells,
                centroid_cell=(round(inst.centroid[0], 2), round(inst.centroid[1], 2)),
                x_m=round(geo.xy_of(*inst.centroid)[0], 4),
                y_m=round(geo.xy_of(*inst.centroid)[1], 4),
                nearest_cell=inst.nearest_cell,
                distance_m=round(inst.distance_m, 4),
                max_confidence=inst.max_confidence,
                frame_keys=[frame_keys[i] for i in inst.frames],
                outline=inst.outline,
            )
            for inst in found
        ]
    if category is not None:
        out.setdefault(category, [])
    return ObjectsResponse(episode_id=episode_id, agent_cell=geo.cell_of(pose.x_m, pose.y_m), instances=out)
