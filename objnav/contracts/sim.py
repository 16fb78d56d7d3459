"""Simulator contracts: episodes, actions, metrics and scene information.

Frames go into Redis (``objnav:frame:{episode_id}-s{step:04d}``) with channels
``rgb`` (480x640x3 uint8), ``depth`` (480x640 float32 metres, planar, 0 = no reading)
and ``semantic`` (480x640 int32 instance ids, 0 = none), and a ``meta`` JSON holding
``episode_id``, ``step``, ``pose`` (:class:`~objnav.contracts.common.Pose`, episode
frame), ``camera`` (:class:`~objnav.contracts.common.Camera`), ``instance_categories``
(``{"<instance id>": "<category>"}`` for the ids visible in the frame) and ``source``
(``"sim:<scene>"``).
"""

from __future__ import annotations

import re
from enum import StrEnum
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from objnav.contracts.common import (
    Action,
    AngleRad,
    Camera,
    CategoryName,
    Identifier,
    Pose,
    PositionM,
)
from objnav.errors import CommonError, ObjnavError, register_codes

MAX_EPISODE_INDEX = 1_000_000
MAX_STEP_ID = 1_000_000
MAX_SCENE_ID_CHARS = 140
SCENE_ID_PATTERN = (
    r"^(procgen:[0-9]{1,10}|file:[A-Za-z0-9][A-Za-z0-9._-]{0,120}"
    r"|gibson:[A-Za-z][A-Za-z0-9_-]{0,63}(/[0-9]{1,3})?)$"
)


class SimError(StrEnum):
    UNKNOWN_SCENE = "UNKNOWN_SCENE"
    UNKNOWN_EPISODE = "UNKNOWN_EPISODE"
    EPISODE_DONE = "EPISODE_DONE"
    GOAL_NOT_IN_SCENE = "GOAL_NOT_IN_SCENE"
    UNKNOWN_GOAL = "UNKNOWN_GOAL"
    NO_VALID_START = "NO_VALID_START"
    SCENE_FILE_INVALID = "SCENE_FILE_INVALID"
    RENDER_TIMEOUT = "RENDER_TIMEOUT"
    RENDERER_UNAVAILABLE = "RENDERER_UNAVAILABLE"
    EPISODE_EXISTS = "EPISODE_EXISTS"
    START_NOT_NAVIGABLE = "START_NOT_NAVIGABLE"
    """An explicit start off the scene's navigable floor (or outside the scene)."""
    GOAL_UNREACHABLE_FROM_START = "GOAL_UNREACHABLE_FROM_START"
    """An explicit start from which no instance of the goal can be reached."""
    EPISODE_BUSY = "EPISODE_BUSY"
    """Another request holds the episode's lock (it expires by itself): retry shortly."""
    STEP_MISMATCH = "STEP_MISMATCH"
    """An action for a step the episode is not at (and not a replay of its last action)."""


register_codes(
    {
        SimError.UNKNOWN_SCENE: 404,
        SimError.UNKNOWN_EPISODE: 404,
        SimError.EPISODE_DONE: 409,
        SimError.GOAL_NOT_IN_SCENE: 422,
        SimError.UNKNOWN_GOAL: 422,
        SimError.NO_VALID_START: 422,
        SimError.SCENE_FILE_INVALID: 422,
        SimError.RENDER_TIMEOUT: 503,
        SimError.RENDERER_UNAVAILABLE: 503,
        SimError.EPISODE_EXISTS: 409,
        SimError.START_NOT_NAVIGABLE: 422,
        SimError.GOAL_UNREACHABLE_FROM_START: 422,
        SimError.EPISODE_BUSY: 409,
        SimError.STEP_MISMATCH: 409,
    }
)


def check_scene_id(scene: str) -> str:
    """The one check of a scene id (every route and every loader): a 422 unless it matches
    :data:`SCENE_ID_PATTERN` (so a ``file:`` name has no ``/``, no ``..`` and no absolute path)."""
    if len(scene) > MAX_SCENE_ID_CHARS or not re.fullmatch(SCENE_ID_PATTERN, scene):
        shown = scene if len(scene) <= 80 else scene[:77] + "..."
        raise ObjnavError(
            CommonError.VALIDATION_ERROR,
            f"invalid scene id {shown!r}: use procgen:<seed>, file:<name> (letters, digits, . _ -) "
            "or gibson:<House>[/<floor>]",
            field="scene",
        )
    return scene


class ScenePose(BaseModel):
    """A pose in the scene frame: the world frame of :class:`SceneInfo` (metres; yaw
    counter-clockwise from +x), not the episode frame of :class:`EpisodeStep`."""

    model_config = ConfigDict(allow_inf_nan=False, frozen=True)

    x_m: PositionM = Field(description="Scene-frame x (m).")
    y_m: PositionM = Field(description="Scene-frame y (m).")
    yaw_rad: AngleRad = Field(description="Scene-frame heading (rad, counter-clockwise from +x).")


class CreateEpisodeRequest(BaseModel):
    scene: str = Field(
        pattern=SCENE_ID_PATTERN,
        max_length=MAX_SCENE_ID_CHARS,
        description="'procgen:<seed>', 'file:<name>' or 'gibson:<House>[/<floor>]'.",
    )
    goal: CategoryName = Field(
        description="Goal category, one of GOAL_CATEGORIES (or any category the scene holds)."
    )
    episode_index: int = Field(
        0,
        ge=0,
        lt=MAX_EPISODE_INDEX,
        description="Picks the start, deterministically (informative only when start_scene is given).",
    )
    episode_id: Identifier | None = Field(None, description="Optional id to use (default: generated).")
    start_scene: ScenePose | None = Field(
        None,
        description=(
            "Explicit start in the scene frame (e.g. an episode file's start converted into the scene): "
            "it must lie on the navigable floor (else START_NOT_NAVIGABLE) with the goal reachable from "
            "it (else GOAL_UNREACHABLE_FROM_START). Default: drawn from (scene, goal, episode_index)."
        ),
    )


class ActionRequest(BaseModel):
    action: Action
    step: int | None = Field(
        None,
        ge=0,
        le=MAX_STEP_ID,
        description=(
            "The step the episode is at before this action (EpisodeStep.step of the last answer). "
            "Given, a retry after a lost reply is idempotent: the same step and action answer the "
            "same EpisodeStep again, without acting twice; any other step is a 409 STEP_MISMATCH."
        ),
    )


class EpisodeStep(BaseModel):
    """The answer to creating an episode (step 0) and to every action."""

    episode_id: str
    scene: str
    goal: str
    step: int = Field(description="Actions taken so far; the frame shows the state after them.")
    action: Action | None = Field(None, description="The action just taken (None at creation).")
    pose: Pose = Field(description="Episode frame: start = origin, x along the start heading.")
    collided: bool = False
    done: bool = False
    frame_key: str
    camera: Camera


class EpisodeMetrics(BaseModel):
    """Habitat's ObjectNav metrics of one episode (final once ``done``)."""

    episode_id: str
    scene: str
    goal: str
    episode_index: int
    steps: int
    done: bool
    stopped: bool
    success: bool = Field(description="Stopped with distance_to_goal_m < 0.1.")
    spl: float = Field(description="success * shortest / max(path, shortest).")
    distance_to_goal_m: float = Field(description="Geodesic distance to the nearest view point.")
    geodesic_start_m: float = Field(description="Shortest path from the start to the nearest view point.")
    path_length_m: float
    collisions: int
    protocol: str = Field(
        "objnav-procgen", description="Success rule in use: 'objnav-procgen' (Habitat's) or 'gibson-semexp'."
    )
    start_scene: ScenePose | None = Field(
        None, description="Where the episode started, scene frame (drawn or given): for evaluation records."
    )


class RoomInfo(BaseModel):
    index: int
    kind: str
    area_m2: float
    polygon_xy_m: list[tuple[float, float]]


class ObjectInfo(BaseModel):
    instance_id: int
    category: str
    room_index: int | None
    center_xyz_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float


class SceneInfo(BaseModel):
    """World-frame facts of a scene (for people and evaluation scripts, not for the policy)."""

    scene: str
    kind: str = Field(description="'procgen' or 'file'.")
    rooms: list[RoomInfo]
    objects: list[ObjectInfo]
    categories: dict[str, int]
    goal_categories: list[str] = Field(description="Goal categories with at least one reachable instance.")
    navigable_area_m2: float
    bounds_xy_m: tuple[float, float, float, float]


class HabitatEpisodeRequest(BaseModel):
    """One unconverted episode of a Habitat ObjectNav file, for the simulator to convert into
    its scene frame (``POST /v1/habitat/episodes/convert``): only the simulator reads house data."""

    episode: Any = Field(description="The episode as the file holds it (a JSON object).")
    where: str = Field("episode", max_length=400, description="Names the episode in error messages.")


class ConvertedEpisode(BaseModel):
    """A Habitat episode converted by the simulator: its scene, goal and start (scene frame)."""

    scene: str
    goal: str
    start_scene: ScenePose
    episode_index: int = 0
