"""Gibson episodes: generated per house and seed (SemExp's rule), or read from Habitat's
ObjectNav JSON (gzip) files and run exactly as given.

Habitat's episode (SemExp's val files)::

    {"episode_id": 5, "scene_id": "gibson_semantic/Collierville.glb",
     "start_position": [x, y, z], "start_rotation": [w, x, y, z],
     "object_category": "tv", "object_id": 5, "floor_id": 0}

``start_rotation`` is a quaternion (w, x, y, z) about +y; ``object_id`` indexes
``GOAL_CATEGORIES``. Positions map into the scene frame by
:class:`~services.sim.gibson.housemap.HouseMap` (scene x = Habitat z, scene y = Habitat x).
"""

from __future__ import annotations

import gzip
import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from objnav.contracts.common import GOAL_CATEGORIES
from objnav.contracts.gibson import HOUSE_NAME_PATTERN, GibsonError, parse_scene_id, scene_id_of
from objnav.contracts.sim import MAX_EPISODE_INDEX, ConvertedEpisode, ScenePose
from objnav.errors import ObjnavError
from objnav.habitat_file import parse_habitat_json, read_habitat_bytes
from services.sim.core.agent import AgentState
from services.sim.core.episode import stable_seed
from services.sim.gibson.build import padded_grids
from services.sim.gibson.housemap import HouseMap, habitat_quaternion_of_yaw, yaw_of_habitat_quaternion
from services.sim.gibson.importer import ensure_house
from services.sim.gibson.protocol import GibsonTask
from services.sim.gibson.settings import GibsonSettings, get_gibson_settings

FLOOR_HEIGHT_TOLERANCE_M = 0.5
ROTATION_TOLERANCE = 1e-3
SCENE_DIR_IN_FILE = "gibson_semantic"


@dataclass(frozen=True)
class GibsonEpisode:
    """One episode: ``start`` in the scene frame; ``episode_index`` picks the start when the
    simulator samples it (generated episodes), and is informative for given starts."""

    scene: str
    goal: str
    start: AgentState
    episode_index: int = 0
    episode_id: str | None = None


class HouseTasks:
    """House maps and their protocol grids (no meshes), cached per scene id."""

    def __init__(self, settings: GibsonSettings | None = None) -> None:
        self.settings = settings or get_gibson_settings()
        self._tasks: dict[str, tuple[HouseMap, GibsonTask]] = {}

    def get(self, scene_id: str) -> tuple[HouseMap, GibsonTask]:
        if scene_id not in self._tasks:
            house, floor = parse_scene_id(scene_id)
            house_map = ensure_house(self.settings.data, self.settings.scene_dir, house, floor)
            grids = padded_grids(
                house_map, self.settings.close_partitions, self.settings.wall_setback_m
            )
            self._tasks[scene_id] = (house_map, GibsonTask(grids))
        return self._tasks[scene_id]


def present_goals(task: GibsonTask) -> list[str]:
    """Goal categories on the floor with a start 1.5-100 m from their region."""
    lo, hi = task.start_range_m
    out = []
    for goal in GOAL_CATEGORIES:
        region, field = task.goal_field(goal)
        if region.any() and (task.start_cells & (field >= lo) & (field <= hi)).any():
            out.append(goal)
    return out


def generate_episodes(
    scene_ids: list[str], seed: int, per_house: int, houses: HouseTasks | None = None
) -> list[GibsonEpisode]:
    """``per_house`` episodes per scene: a goal drawn among those present, a start drawn on
    the navigable floor 1.5-100 m from its region; the simulator draws the same start from
    (scene, goal, episode_index)."""
    houses = houses or HouseTasks()
    out = []
    for scene_id in scene_ids:
        _, task = houses.get(scene_id)
        goals = present_goals(task)
        if not goals:
            raise ObjnavError(
                GibsonError.GIBSON_EPISODE_INVALID, f"{scene_id} holds no reachable goal", scene=scene_id
            )
        rng = np.random.default_rng(stable_seed("gibson-episodes", scene_id, seed))
        for i in range(per_house):
            goal = goals[int(rng.integers(len(goals)))]
            index = int(rng.integers(MAX_EPISODE_INDEX))
            start = task.sample_start(task.navgrid, task.goal_field(goal)[1], scene_id, goal, index)
            out.append(GibsonEpisode(scene_id, goal, start, index, f"{scene_id}-s{seed}-{i:03d}"))
    return out


def _invalid(where: str, message: str, **details: Any) -> ObjnavError:
    return ObjnavError(GibsonError.GIBSON_EPISODE_INVALID, f"{where}: {message}", **details)


def _numbers(where: str, value: Any, count: int, name: str) -> tuple[float, ...]:
    if (
        not isinstance(value, list)
        or len(value) != count
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise _invalid(where, f"{name} must be {count} finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def episode_from_habitat(raw: Any, houses: HouseTasks, where: str = "episode") -> GibsonEpisode:
    """One Habitat ObjectNav episode in the scene frame; typed errors naming the problem."""
    if not isinstance(raw, dict):
        raise _invalid(where, "not a JSON object")
    scene_path = raw.get("scene_id")
    house = PurePosixPath(scene_path).stem if isinstance(scene_path, str) else None
    if house is None or not re.fullmatch(HOUSE_NAME_PATTERN, house):
        raise _invalid(
            where, f"scene_id {scene_path!r} does not name a house (e.g. gibson_semantic/Allensville.glb)"
        )
    floor = raw.get("floor_id", 0)
    if not isinstance(floor, int) or isinstance(floor, bool) or not 0 <= floor < 1000:
        raise _invalid(where, f"floor_id {floor!r} is not 0..999")
    scene_id = scene_id_of(house, floor)
    goal = raw.get("object_category")
    if goal not in GOAL_CATEGORIES:
        raise _invalid(
            where, f"object_category {goal!r} is not one of {list(GOAL_CATEGORIES)}", scene=scene_id
        )
    object_id = raw.get("object_id")
    if object_id is not None and object_id != GOAL_CATEGORIES.index(goal):
        raise _invalid(
            where, f"object_id {object_id!r} disagrees with object_category {goal!r}", scene=scene_id
        )
    px, py, pz = _numbers(where, raw.get("start_position"), 3, "start_position")
    position = (px, py, pz)
    w, x, y, z = _numbers(where, raw.get("start_rotation"), 4, "start_rotation (w, x, y, z)")
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if norm < 0.5 or abs(x) / norm > ROTATION_TOLERANCE or abs(z) / norm > ROTATION_TOLERANCE:
        raise _invalid(where, f"start_rotation {[w, x, y, z]} is not a rotation about +y", scene=scene_id)
    try:
        house_map, task = houses.get(scene_id)
    except ObjnavError as exc:  # e.g. an unknown house: the same code, naming the episode
        raise ObjnavError(exc.code, f"{where}: {exc.message}", **exc.details) from None
    if abs(position[1] - house_map.floor_height_m) > FLOOR_HEIGHT_TOLERANCE_M:
        raise _invalid(
            where,
            f"start height {position[1]} m is not on floor {floor} ({house_map.floor_height_m} m)",
            scene=scene_id,
        )
    sx, sy = house_map.scene_xy_of_habitat(position)
    if not task.navgrid.is_navigable_xy(sx, sy):
        raise _invalid(
            where, f"start {list(position)} is off the navigable floor of {scene_id}", scene=scene_id
        )
    region, field = task.goal_field(goal)
    if not region.any():
        raise _invalid(where, f"{scene_id} holds no {goal!r}", scene=scene_id, goal=goal)
    row, col = task.navgrid.frame.cell_of(sx, sy)
    if not math.isfinite(field[row, col]):
        raise _invalid(
            where, f"no {goal!r} is reachable from the start in {scene_id}", scene=scene_id, goal=goal
        )
    episode_id = raw.get("episode_id")
    start = AgentState(sx, sy, yaw_of_habitat_quaternion((w / norm, x / norm, y / norm, z / norm)))
    index = episode_id if isinstance(episode_id, int) and 0 <= episode_id < MAX_EPISODE_INDEX else 0
    return GibsonEpisode(
        scene_id, goal, start, index, None if episode_id is None else f"{scene_id}-e{episode_id}"
    )


def convert_habitat_episode(raw: Any, houses: HouseTasks, where: str) -> ConvertedEpisode:
    """What the simulator answers for one episode of a Habitat file: its start in the scene frame."""
    episode = episode_from_habitat(raw, houses, where)
    start = ScenePose(x_m=episode.start.x_m, y_m=episode.start.y_m, yaw_rad=episode.start.yaw_rad)
    return ConvertedEpisode(
        scene=episode.scene, goal=episode.goal, start_scene=start, episode_index=episode.episode_index
    )


def read_habitat_episodes(path: Path, houses: HouseTasks | None = None) -> list[GibsonEpisode]:
    """Every episode of a Habitat ObjectNav file (``.json.gz`` or ``.json``), validated whole."""
    houses = houses or HouseTasks()
    episodes = parse_habitat_json(read_habitat_bytes(path), path.name)
    return [episode_from_habitat(e, houses, f"{path.name} episode {i}") for i, e in enumerate(episodes)]


def iter_episode_file(path: Path, houses: HouseTasks | None = None) -> Iterator[tuple[str, str, AgentState]]:
    """(scene, goal, start) per episode of a Habitat file, for ``World.new_episode(..., start=start)``."""
    for episode in read_habitat_episodes(path, houses):
        yield episode.scene, episode.goal, episode.start


def episode_to_habitat(episode: GibsonEpisode, house_map: HouseMap, numeric_id: int) -> dict[str, Any]:
    x_h, y_h, z_h = house_map.habitat_of_scene_xy(episode.start.x_m, episode.start.y_m)
    return {
        "episode_id": numeric_id,
        "scene_id": f"{SCENE_DIR_IN_FILE}/{house_map.house}.glb",
        "start_position": [x_h, y_h, z_h],
        "start_rotation": list(habitat_quaternion_of_yaw(episode.start.yaw_rad)),
        "object_category": episode.goal,
        "object_id": GOAL_CATEGORIES.index(episode.goal),
        "floor_id": house_map.floor,
    }


def write_habitat_episodes(
    path: Path, episodes: list[GibsonEpisode], houses: HouseTasks | None = None
) -> None:
    """Habitat ObjectNav JSON (gzip when the name ends in .gz). The bytes depend on the episodes
    only (gzip header time 0): the file's sha256 enters the run id, so a regenerated file
    continues the same run."""
    houses = houses or HouseTasks()
    body = {"episodes": [episode_to_habitat(e, houses.get(e.scene)[0], i) for i, e in enumerate(episodes)]}
    text = json.dumps(body).encode()
    path.write_bytes(gzip.compress(text, mtime=0) if path.suffix == ".gz" else text)
