"""Own scenes: a mesh file plus a JSON sidecar (files generated here with trimesh)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.agent import AgentState
from services.sim.core.meshfile import Y_UP_TO_Z_UP, load_scene_file
from services.sim.settings import SimSettings
from services.sim.world import World

OBJECTS = [
    {"category": "chair", "center_m": [2.0, 2.0, 0.45], "size_m": [0.5, 0.5, 0.9], "yaw_rad": 0.0},
    {"category": "bed", "center_m": [4.5, 3.5, 0.3], "size_m": [1.4, 2.0, 0.6], "yaw_rad": 0.0},
]


def _box(
    size: tuple[float, float, float], center: tuple[float, float, float], rgb: tuple[int, int, int]
) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation(center)
    mesh.visual.face_colors = [*rgb, 255]
    return mesh


def room_meshes() -> list[trimesh.Trimesh]:
    """A 6 m x 5 m room with a chair (seat, back, legs) and a bed."""
    parts = [_box((6.0, 5.0, 0.02), (3.0, 2.5, -0.01), (150, 110, 80))]
    for size, centre in (
        ((6.0, 0.1, 2.5), (3.0, 0.0, 1.25)),
        ((6.0, 0.1, 2.5), (3.0, 5.0, 1.25)),
        ((0.1, 5.0, 2.5), (0.0, 2.5, 1.25)),
        ((0.1, 5.0, 2.5), (6.0, 2.5, 1.25)),
    ):
        parts.append(_box(size, centre, (220, 220, 210)))
    parts.append(_box((0.5, 0.5, 0.05), (2.0, 2.0, 0.45), (60, 60, 140)))
    parts.append(_box((0.5, 0.05, 0.45), (2.0, 1.775, 0.675), (60, 60, 140)))
    parts += [
        _box((0.04, 0.04, 0.42), (2.0 + sx * 0.2, 2.0 + sy * 0.2, 0.21), (90, 60, 40))
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]
    parts.append(_box((1.4, 2.0, 0.6), (4.5, 3.5, 0.3), (200, 200, 200)))
    return parts


def write_scene(directory: Path, name: str, up_axis: str = "z", suffix: str = ".glb") -> None:
    mesh = trimesh.util.concatenate(room_meshes())
    if up_axis == "y":
        mesh.apply_transform(np.linalg.inv(Y_UP_TO_Z_UP))
    mesh.export(directory / f"{name}{suffix}")
    (directory / f"{name}.json").write_text(
        json.dumps(
            {
                "up_axis": up_axis,
                "objects": OBJECTS,
                "rooms": [{"kind": "bedroom", "polygon_xy_m": [[0, 0], [6, 0], [6, 5], [0, 5]]}],
            }
        )
    )


def test_loads_objects_rooms_and_structure(tmp_path: Path) -> None:
    write_scene(tmp_path, "room")
    scene = load_scene_file("file:room", tmp_path)
    assert scene.categories() == {"bed": 1, "chair": 1}
    chair = scene.instances_of("chair")[0]
    assert sum(len(p.mesh.faces) for p in chair.parts) == 6 * 12  # seat, back, 4 legs
    assert scene.rooms[0].kind == "bedroom" and scene.rooms[0].area_m2 == pytest.approx(30.0)
    assert scene.floor_z_m == pytest.approx(-0.02)


@pytest.mark.parametrize(("up_axis", "suffix"), [("z", ".glb"), ("y", ".glb"), ("z", ".obj")])
def test_scene_renders_with_instance_ids_and_navigates(tmp_path: Path, up_axis: str, suffix: str) -> None:
    write_scene(tmp_path, "room", up_axis, suffix)
    world = World(SimSettings(scene_dir=tmp_path))
    try:
        loaded = world.scene("file:room")
        nav = loaded.nav
        assert 20.0 < nav.navigable_area_m2() < 27.0
        assert not nav.is_navigable_xy(2.0, 2.0) and nav.is_navigable_xy(2.0, 3.5)
        chair_id = loaded.scene.instances_of("chair")[0].instance_id
        obs = loaded.render(AgentState(2.0, 4.2, -math.pi / 2, 0.0))  # looking at the chair from 2.2 m
        assert (obs.semantic == chair_id).sum() > 500
        state = world.new_episode("e1", "file:room", "bed", 0)
        assert state.geodesic_start_m >= 3.0
    finally:
        world.close()


def _error(tmp_path: Path) -> ObjnavError:
    with pytest.raises(ObjnavError) as err:
        load_scene_file("file:room", tmp_path)
    return err.value


def test_missing_mesh_is_unknown_scene(tmp_path: Path) -> None:
    assert _error(tmp_path).code == SimError.UNKNOWN_SCENE


def test_missing_or_malformed_sidecar(tmp_path: Path) -> None:
    write_scene(tmp_path, "room")
    sidecar = tmp_path / "room.json"
    good = sidecar.read_text()
    sidecar.unlink()
    assert _error(tmp_path).code == SimError.SCENE_FILE_INVALID
    for bad in ("{not json", json.dumps({"up_axis": "x"}), json.dumps({"objects": [{"category": "bed"}]})):
        sidecar.write_text(bad)
        err = _error(tmp_path)
        assert err.code == SimError.SCENE_FILE_INVALID and "room.json" in err.message
    empty_box = json.loads(good)
    empty_box["objects"].append({"category": "tv", "center_m": [5.5, 0.5, 2.0], "size_m": [0.2, 0.2, 0.2]})
    sidecar.write_text(json.dumps(empty_box))
    assert "tv" in _error(tmp_path).message


def test_corrupt_mesh_file(tmp_path: Path) -> None:
    write_scene(tmp_path, "room")
    (tmp_path / "room.glb").write_bytes(b"glTF" + b"\x00" * 40)
    assert _error(tmp_path).code == SimError.SCENE_FILE_INVALID
