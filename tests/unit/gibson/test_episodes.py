"""Gibson episodes: SemExp's generation rule on all training houses, Habitat JSON in and out."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.gibson import GibsonError
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.gibson.episodes import (
    HouseTasks,
    episode_from_habitat,
    generate_episodes,
    iter_episode_file,
    read_habitat_episodes,
    write_habitat_episodes,
)
from services.sim.gibson.housemap import yaw_of_habitat_quaternion
from services.sim.gibson.importer import imported_houses
from services.sim.gibson.settings import GibsonSettings

PER_HOUSE = 5


@pytest.fixture(scope="module")
def houses(gibson_file: Path, gibson_scene_dir: Path) -> HouseTasks:
    return HouseTasks(GibsonSettings(data=gibson_file.parent, scene_dir=gibson_scene_dir))


@pytest.fixture(scope="module")
def scene_ids(gibson_scene_dir: Path) -> list[str]:
    ids = [f"gibson:{h}" for h in imported_houses(gibson_scene_dir)]
    assert len(ids) == 25
    return ids


def _rotate(q: tuple[float, float, float, float], v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q = (w, x, y, z) (Hamilton product q v q*)."""
    w, u = q[0], np.asarray(q[1:])
    return 2 * np.dot(u, v) * u + (w * w - np.dot(u, u)) * v + 2 * w * np.cross(u, v)


def test_every_generated_start_is_on_navigable_floor_in_range(
    houses: HouseTasks, scene_ids: list[str]
) -> None:
    episodes = generate_episodes(scene_ids, seed=0, per_house=PER_HOUSE, houses=houses)
    assert len(episodes) == PER_HOUSE * len(scene_ids)
    for e in episodes:
        house_map, task = houses.get(e.scene)
        # SemExp's own cell formula on the Habitat position of the start
        row, col = house_map.map_cell_of_habitat(house_map.habitat_of_scene_xy(e.start.x_m, e.start.y_m))
        assert house_map.navigable_map[row, col], e
        _region, field = task.goal_field(e.goal)
        assert house_map.category_grid(e.goal).any()
        grid_row, grid_col = task.navgrid.frame.cell_of(e.start.x_m, e.start.y_m)
        assert 1.5 <= field[grid_row, grid_col] <= 100.0
    assert generate_episodes(scene_ids[:2], 0, PER_HOUSE, houses) == episodes[: 2 * PER_HOUSE]
    assert generate_episodes(scene_ids[:2], 1, PER_HOUSE, houses) != episodes[: 2 * PER_HOUSE]


def test_habitat_round_trip_keeps_cell_and_heading(
    houses: HouseTasks, scene_ids: list[str], tmp_path: Path
) -> None:
    episodes = generate_episodes(scene_ids, seed=3, per_house=2, houses=houses)
    path = tmp_path / "val.json.gz"
    write_habitat_episodes(path, episodes, houses)
    raw = json.loads(gzip.decompress(path.read_bytes()))["episodes"]
    back = read_habitat_episodes(path, houses)
    assert len(back) == len(episodes)
    for e, b, r in zip(episodes, back, raw, strict=True):
        house_map, task = houses.get(e.scene)
        assert (b.scene, b.goal) == (e.scene, e.goal)
        assert task.navgrid.frame.cell_of(b.start.x_m, b.start.y_m) == task.navgrid.frame.cell_of(
            e.start.x_m, e.start.y_m
        )
        assert house_map.map_cell_of_habitat(tuple(r["start_position"])) == house_map.map_cell_of_habitat(
            house_map.habitat_of_scene_xy(e.start.x_m, e.start.y_m)
        )
        assert abs(math.remainder(b.start.yaw_rad - e.start.yaw_rad, 2 * math.pi)) < 1e-9
        # the heading agrees with Habitat's: the agent looks along its rotated -z
        forward = _rotate(tuple(r["start_rotation"]), np.array([0.0, 0.0, -1.0]))
        assert forward[2] == pytest.approx(math.cos(b.start.yaw_rad), abs=1e-9)  # scene x = Habitat z
        assert forward[0] == pytest.approx(math.sin(b.start.yaw_rad), abs=1e-9)  # scene y = Habitat x
    assert [t[:2] for t in iter_episode_file(path, houses)] == [(e.scene, e.goal) for e in episodes]


def test_provenance_quaternion_heading() -> None:
    q = (0.4480, 0.0, 0.8940, 0.0)
    n = math.sqrt(sum(c * c for c in q))
    yaw = yaw_of_habitat_quaternion(tuple(c / n for c in q))
    forward = _rotate(tuple(c / n for c in q), np.array([0.0, 0.0, -1.0]))
    assert (math.cos(yaw), math.sin(yaw)) == pytest.approx((forward[2], forward[0]), abs=1e-9)


def _habitat(**overrides: object) -> dict[str, object]:
    base: dict[str, object] = {
        "episode_id": 1,
        "scene_id": "gibson_semantic/Allensville.glb",
        "start_position": [0.0, 0.0, 0.0],
        "start_rotation": [1.0, 0.0, 0.0, 0.0],
        "object_category": "bed",
        "object_id": 3,
        "floor_id": 0,
    }
    return {**base, **overrides}


def _navigable_position(houses: HouseTasks) -> list[float]:
    house_map, _ = houses.get("gibson:Allensville")
    rows, cols = np.nonzero(house_map.navigable_map)
    r, c = int(rows[len(rows) // 2]), int(cols[len(cols) // 2])
    return [house_map.min_y_m + (r + 0.5) / 20, 0.0, house_map.min_x_m + (c + 0.5) / 20]


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        ({"start_position": [50.0, 0.0, 50.0]}, "off the navigable floor"),
        ({"object_category": "tv", "object_id": 5}, "holds no 'tv'"),
        ({"object_category": "sofa"}, "object_category"),
        ({"object_id": 0}, "disagrees"),
        ({"start_rotation": [0.7071, 0.7071, 0.0, 0.0]}, "about +y"),
        ({"start_rotation": [1.0, 0.0]}, "start_rotation"),
        ({"scene_id": 7}, "does not name a house"),
        ({"floor_id": -1}, "floor_id"),
    ],
)
def test_bad_episodes_are_typed(houses: HouseTasks, overrides: dict[str, object], needle: str) -> None:
    raw = _habitat(start_position=_navigable_position(houses))
    assert episode_from_habitat(raw, houses).goal == "bed"
    with pytest.raises(ObjnavError) as exc:
        episode_from_habitat({**raw, **overrides}, houses)
    assert exc.value.code == GibsonError.GIBSON_EPISODE_INVALID and needle in exc.value.message


def test_unknown_house_and_unreadable_files(houses: HouseTasks, tmp_path: Path) -> None:
    with pytest.raises(ObjnavError) as exc:
        episode_from_habitat(_habitat(scene_id="gibson_semantic/Atlantis.glb"), houses)
    assert exc.value.code == SimError.UNKNOWN_SCENE
    assert exc.value.message.startswith("episode: ")  # names the episode it came from
    with pytest.raises(ObjnavError) as exc:
        read_habitat_episodes(tmp_path / "missing.json.gz", houses)
    assert exc.value.code == GibsonError.GIBSON_EPISODE_INVALID and "not readable" in exc.value.message
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(b"\x1f\x8b" + b"broken")
    with pytest.raises(ObjnavError) as exc:
        read_habitat_episodes(bad, houses)
    assert exc.value.code == GibsonError.GIBSON_EPISODE_INVALID
    wrong = tmp_path / "wrong.json"
    wrong.write_text('{"episode": []}')
    with pytest.raises(ObjnavError) as exc:
        read_habitat_episodes(wrong, houses)
    assert "episodes" in exc.value.message
