"""Mapper contracts: observations in, layout map, frontiers (with their frames) and objects out.

Routes (all under ``/v1/episodes/{episode_id}``):

- ``POST observations`` :class:`ObservationRequest` -> :class:`ObservationResponse`
- ``GET frontiers`` -> :class:`FrontiersResponse`
- ``POST detections`` :class:`DetectionsRequest` -> :class:`DetectionsResponse`
- ``GET objects[?category=]`` -> :class:`ObjectsResponse`
- ``POST objects/forget`` :class:`ForgetObjectRequest` -> :class:`ForgetObjectResponse`
- ``GET map`` -> encoded array (3, H, W) uint8 (obstacle, explored, collision), media type
  :data:`objnav.encoding.ARRAY_MEDIA_TYPE`; the map version is in the ``x-map-version`` header
- ``GET map.png`` -> a picture for people
- ``DELETE`` -> forget the episode

Grid cells are ``(row, col)`` of :class:`objnav.geometry.MapGeometry`; points are in the episode
frame (metres).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated

from pydantic import BaseModel, Field

from objnav.contracts.common import Camera, Detection, FrameKey, Pose
from objnav.errors import register_codes

MAP_VERSION_HEADER = "x-map-version"
MAP_CHANNELS_ORDER: tuple[str, ...] = ("obstacle", "explored", "collision")
"""Channel order of ``GET map`` (same names as :mod:`objnav.layout_map`)."""


class MapperError(StrEnum):
    EPISODE_NOT_FOUND = "EPISODE_NOT_FOUND"
    """No observation was ever integrated for this episode (or its keys expired)."""
    BAD_DEPTH = "BAD_DEPTH"
    """Depth of the wrong dtype or shape (for its camera)."""
    NO_CAMERA = "NO_CAMERA"
    """Neither the frame's meta nor the request says which camera took the frame."""
    POSE_JUMP = "POSE_JUMP"
    """The pose moved implausibly far since the previous observation (and no teleport was declared)."""
    POSE_OFF_MAP = "POSE_OFF_MAP"
    """The pose lies outside the episode map."""
    FRAME_NOT_INTEGRATED = "FRAME_NOT_INTEGRATED"
    """Detections for a frame whose pose is unknown (not integrated, no pose in the request or meta)."""
    BAD_DETECTION = "BAD_DETECTION"
    """A detection box outside the image or empty."""
    MASK_SIZE_MISMATCH = "MASK_SIZE_MISMATCH"
    """A detection's mask is not the size of the frame (objnav.contracts.masks)."""
    MASK_COUNTS_MISMATCH = "MASK_COUNTS_MISMATCH"
    """A detection mask's run lengths do not sum to its height x width."""
    MASK_EMPTY = "MASK_EMPTY"
    """A detection's mask covers no pixel."""
    INSTANCE_NOT_FOUND = "INSTANCE_NOT_FOUND"
    """No localised instance of the category holds the cell named (``POST objects/forget``)."""


register_codes(
    {
        MapperError.EPISODE_NOT_FOUND: 404,
        MapperError.BAD_DEPTH: 422,
        MapperError.NO_CAMERA: 422,
        MapperError.POSE_JUMP: 422,
        MapperError.POSE_OFF_MAP: 422,
        MapperError.FRAME_NOT_INTEGRATED: 409,
        MapperError.BAD_DETECTION: 422,
        MapperError.MASK_SIZE_MISMATCH: 422,
        MapperError.MASK_COUNTS_MISMATCH: 422,
        MapperError.MASK_EMPTY: 422,
        MapperError.INSTANCE_NOT_FOUND: 404,
    }
)

Cell = tuple[int, int]


class ObservationRequest(BaseModel):
    frame_key: FrameKey = Field(description="Redis key (or id) of a frame with a `depth` channel.")
    pose: Pose
    collided: bool = Field(False, description="The forward move that led here was blocked.")
    teleport: bool = Field(False, description="Allow any distance from the previous pose.")
    camera: Camera | None = Field(None, description="Used only when the frame's meta has no camera.")


class ObservationResponse(BaseModel):
    episode_id: str
    observation_index: int = Field(description="0 for the episode's first observation.")
    map_version: int
    agent_cell: Cell
    mapped_points: int = Field(description="Depth samples that landed on the map.")
    new_obstacle_cells: int
    new_explored_cells: int
    explored_cells: int
    invalid_depth_px: int = Field(description="NaN, infinite or negative depth pixels (treated as 0).")
    collision_cells: int = Field(description="Cells marked by this observation's collision.")


class FrontierView(BaseModel):
    frame_key: str
    observation_index: int
    weight: float = Field(
        ge=0.0,
        le=1.0,
        description="Mean over the chain's cells of covered x view-centre confidence "
        "(0.25 at the edges, 1 on the centre line).",
    )


class Frontier(BaseModel):
    id: str = Field(description="'r{row}c{col}' of the candidate cell: stable while the chain is.")
    rank: int = Field(description="0 = best cost-utility.")
    cell: Cell = Field(description="The candidate (goal) cell: the chain cell nearest its centroid.")
    x_m: float = Field(description="Episode-frame x of the candidate cell.")
    y_m: float = Field(description="Episode-frame y of the candidate cell.")
    centroid_cell: tuple[float, float] = Field(description="Mean (row, col) of the chain.")
    centroid_xy_m: tuple[float, float] = Field(description="The chain's centroid in the episode frame.")
    size_cells: int
    distance_m: float = Field(
        description="FMM path distance from the agent to the candidate cell or its goal region, on the "
        "planner's traversable cells (obstacles grown by the agent's radius)."
    )
    utility: float = Field(description="Cost-utility: size + 8 if distance < 3 m (thesis).")
    cells: list[Cell] = Field(description="The chain's cells.")
    observation_keys: list[str] = Field(
        description="Frame keys of the observations that describe it (<= 8, oldest first)."
    )
    observation_indices: list[int]
    views: list[FrontierView] = Field(
        default_factory=list,
        description="With `?context=true`: every observation whose field of view covers the chain's "
        "cells (within vision range), weighted by the share covered and how near the view's centre "
        "they are (<= 16, heaviest first). The frames a value map reads the frontier's value from.",
    )
    region_id: int | None = Field(
        None, description="With `?context=true`: the explored region (room) the chain opens from."
    )


class Region(BaseModel):
    """A room of the explored map: connected free space cut where it narrows to a doorway."""

    id: int
    area_m2: float = Field(description="Explored free area.")
    objects: list[str] = Field(description="One category word per object instance localised in it.")
    observations: int = Field(description="Observations taken from inside it.")
    goal_seen: bool = Field(
        False, description="An instance of the `goal` query parameter's category is localised in it."
    )


class FrontiersResponse(BaseModel):
    episode_id: str
    map_version: int
    agent_cell: Cell
    window_origin_cell: Cell = Field(description="Top-left cell of the local window searched.")
    window_size_cells: int
    observations: int = Field(description="Observations considered for the contextual representation.")
    frontiers: list[Frontier]
    regions: list[Region] = Field(
        default_factory=list, description="With `?context=true`: the regions the frontiers open from."
    )


class DetectionsRequest(BaseModel):
    frame_key: FrameKey
    detections: list[Detection] = Field(max_length=256)
    pose: Pose | None = Field(None, description="Default: the pose this frame was integrated with.")


class LocalisedDetection(BaseModel):
    """Where one detection of the request landed on the map (only detections with cells)."""

    index: int = Field(description="Position of the detection in the request.")
    category: str
    confidence: float = Field(description="The detection's confidence.")
    cells: int = Field(description="Distinct map cells it covers (new or not).")
    nearest_range_m: float = Field(
        description="Horizontal distance from the frame's pose to its nearest cell: the object's range "
        "by depth."
    )
    nearest_xy_m: tuple[float, float] = Field(description="Episode-frame centre of that nearest cell.")
    centroid_xy_m: tuple[float, float] = Field(description="Mean of its cells' centres, episode frame.")


class DetectionsResponse(BaseModel):
    episode_id: str
    frame_key: str
    cells_added: dict[str, int] = Field(description="New object cells per category.")
    skipped: list[str] = Field(default_factory=list, description="Why some detections added nothing.")
    localised: list[LocalisedDetection] = Field(
        default_factory=list, description="Each detection that landed on the map, in request order."
    )


class ForgetObjectRequest(BaseModel):
    """Forget one localised instance: the connected group of ``category`` cells holding ``cell``."""

    category: str = Field(min_length=1, max_length=64)
    cell: tuple[Annotated[int, Field(ge=0, lt=1 << 20)], Annotated[int, Field(ge=0, lt=1 << 20)]] = Field(
        description="A (row, col) of the instance, e.g. its ObjectInstance.nearest_cell."
    )


class ForgetObjectResponse(BaseModel):
    episode_id: str
    category: str
    cells_removed: int


class ObjectInstance(BaseModel):
    category: str
    cells: int
    centroid_cell: tuple[float, float]
    x_m: float
    y_m: float
    nearest_cell: Cell = Field(description="The instance's cell nearest to the agent.")
    distance_m: float = Field(description="Straight-line distance from the agent to nearest_cell.")
    max_confidence: float
    frame_keys: list[str] = Field(description="Frames it was seen in (oldest first).")
    outline: list[Cell] | None = Field(
        None,
        description="Its cells with a neighbour outside it (row-major), for the category asked for "
        "with ?outline_of=: the goal to plan to, so the way leads to the object's nearest reachable side.",
    )


class ObjectsResponse(BaseModel):
    episode_id: str
    agent_cell: Cell
    instances: dict[str, list[ObjectInstance]] = Field(description="Per category, nearest instance first.")

    def nearest(self, category: str) -> ObjectInstance | None:
        found = self.instances.get(category) or []
        return found[0] if found else None
