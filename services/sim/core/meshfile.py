"""Own scenes: a mesh file (``.glb``, ``.gltf`` or ``.obj``) and a JSON sidecar listing object instances.

``file:<name>`` loads ``<scene_dir>/<name>.glb`` (or ``.gltf``, ``.obj``) and ``<scene_dir>/<name>.json``::

    {
      "up_axis": "z",                 # "z" (default) or "y" (glTF, Habitat, Gibson .glb)
      "floor_z_m": 0.0,               # optional: the floor's height (default: lowest vertex)
      "objects": [                    # z-up world frame, metres
        {"category": "chair", "center_m": [x, y, z], "size_m": [w, d, h], "yaw_rad": 0.0}
      ],
      "rooms": [{"kind": "bedroom", "polygon_xy_m": [[x, y], ...]}]   # optional
    }

Faces whose centroid lies inside an object's box (grown by 2 cm) become that object's
mesh, so its pixels carry its instance id; the rest is structure. Colours come from the
file's materials or textures, one mesh part per quantised colour.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh
from pydantic import BaseModel, Field, ValidationError

from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError, first_validation_problem
from services.sim.core.meshes import Part
from services.sim.core.scene import FILE_PREFIX, OrientedBox, Scene, SceneObject, SceneRoom

MESH_SUFFIXES = (".glb", ".gltf", ".obj")
MAX_FILE_NAME_CHARS = 121
"""Longest ``file:`` name (as SCENE_ID_PATTERN allows): a longer one is unknown, never an OSError."""
BOX_MARGIN_M = 0.02
COLOUR_LEVELS = 16
DEFAULT_RGB = (180, 180, 180)
Y_UP_TO_Z_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


class SidecarObject(BaseModel):
    category: str = Field(min_length=1, max_length=64)
    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0


class SidecarRoom(BaseModel):
    kind: str
    polygon_xy_m: list[tuple[float, float]] = Field(min_length=3)


class Sidecar(BaseModel):
    up_axis: Literal["z", "y"] = "z"
    floor_z_m: float | None = None
    objects: list[SidecarObject] = Field(default_factory=list, max_length=10_000)
    rooms: list[SidecarRoom] = Field(default_factory=list)


def _invalid(message: str, **details: object) -> ObjnavError:
    return ObjnavError(SimError.SCENE_FILE_INVALID, message, **details)


def _inside(path: Path, folder: Path) -> bool:
    """Whether ``path``, symlinks resolved, lies inside ``folder`` (also resolved)."""
    try:
        return path.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a symlink loop or an unreadable component
        return False


def find_files(name: str, scene_dir: Path) -> tuple[Path, Path]:
    """``<name>.<suffix>`` and ``<name>.json`` inside ``scene_dir``; names that leave the folder
    (a separator, ``..``, an absolute path, a symlink pointing out) are unknown scenes. Messages
    name the files, never the host's folders."""
    scene = f"{FILE_PREFIX}{name}"
    unknown = ObjnavError(
        SimError.UNKNOWN_SCENE,
        f"no scene {scene!r}: no {name}{{{','.join(MESH_SUFFIXES)}}} in the scene folder",
        scene=scene,
    )
    if not name or Path(name).name != name or name in {".", ".."} or len(name) > MAX_FILE_NAME_CHARS:
        raise unknown
    for suffix in MESH_SUFFIXES:
        mesh = scene_dir / f"{name}{suffix}"
        if mesh.is_file() and _inside(mesh, scene_dir):
            sidecar = scene_dir / f"{name}.json"
            if not (sidecar.is_file() and _inside(sidecar, scene_dir)):
                raise _invalid(f"scene {name!r}: sidecar {sidecar.name} is missing", file=sidecar.name)
            return mesh, sidecar
    raise unknown


def read_sidecar(path: Path) -> Sidecar:
    try:
        return Sidecar.model_validate(json.loads(path.read_text()))
    except OSError as exc:
        raise _invalid(f"{path.name}: not readable: {exc.strerror}", file=path.name) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _invalid(f"{path.name}: not readable JSON: {exc}", file=path.name) from None
    except ValidationError as exc:
        raise _invalid(f"{path.name}: {first_validation_problem(exc)}", file=path.name) from None


def _face_colours(mesh: trimesh.Trimesh) -> np.ndarray:
    try:
        colours = np.asarray(mesh.visual.to_color().face_colors)[:, :3]
    except Exception:  # visuals trimesh cannot turn into colours
        return np.tile(np.array(DEFAULT_RGB, np.uint8), (len(mesh.faces), 1))
    return colours.astype(np.uint8)


def read_meshes(path: Path, up_axis: str) -> list[trimesh.Trimesh]:
    try:
        loaded = trimesh.load(path, force="scene")
        meshes = [m for m in loaded.dump() if isinstance(m, trimesh.Trimesh) and len(m.faces)]
    except Exception as exc:  # trimesh raises many types for broken files
        reason = str(exc).replace(str(path.parent), "<scene folder>")  # never a host path
        raise _invalid(
            f"{path.name}: not a readable mesh: {type(exc).__name__}: {reason[:200]}", file=path.name
        ) from None
    if not meshes:
        raise _invalid(f"{path.name}: holds no triangles", file=path.name)
    if up_axis == "y":
        for mesh in meshes:
            mesh.apply_transform(Y_UP_TO_Z_UP)
    return meshes


def _parts(mesh: trimesh.Trimesh, faces: np.ndarray, colours: np.ndarray) -> list[Part]:
    step = 256 // COLOUR_LEVELS
    quantised = (colours[faces] // step) * step + step // 2
    parts = []
    for rgb in np.unique(quantised, axis=0):
        chosen = faces[(quantised == rgb).all(axis=1)]
        sub = mesh.submesh([chosen], append=True)
        parts.append(Part(sub, (int(rgb[0]), int(rgb[1]), int(rgb[2]))))
    return parts


def load_scene_file(scene_id: str, scene_dir: Path) -> Scene:
    name = scene_id[len(FILE_PREFIX) :]
    mesh_path, sidecar_path = find_files(name, scene_dir)
    sidecar = read_sidecar(sidecar_path)
    meshes = read_meshes(mesh_path, sidecar.up_axis)
    floor_z = sidecar.floor_z_m
    if floor_z is None:
        floor_z = float(min(m.vertices[:, 2].min() for m in meshes))
    boxes = [
        OrientedBox((o.center_m[0], o.center_m[1]), o.yaw_rad, o.size_m, o.center_m[2] - o.size_m[2] / 2)
        for o in sidecar.objects
    ]
    structure: list[Part] = []
    object_parts: list[list[Part]] = [[] for _ in boxes]
    for mesh in meshes:
        colours = _face_colours(mesh)
        owner = np.full(len(mesh.faces), -1)
        centroids = mesh.triangles_center
        for i, box in enumerate(boxes):
            free = owner < 0
            owner[free & box.contains(centroids, BOX_MARGIN_M)] = i
        structure += _parts(mesh, np.flatnonzero(owner < 0), colours) if (owner < 0).any() else []
        for i in np.unique(owner[owner >= 0]):
            object_parts[i] += _parts(mesh, np.flatnonzero(owner == i), colours)
    objects = [
        SceneObject(i + 1, o.category, boxes[i], tuple(object_parts[i]))
        for i, o in enumerate(sidecar.objects)
        if object_parts[i]
    ]
    empty = [o.category for i, o in enumerate(sidecar.objects) if not object_parts[i]]
    if empty:
        raise _invalid(f"{sidecar_path.name}: no mesh faces inside the boxes of {empty}", objects=empty)
    rooms = [SceneRoom(i, r.kind, tuple(r.polygon_xy_m)) for i, r in enumerate(sidecar.rooms)]
    if not structure:
        raise _invalid(f"{mesh_path.name}: no structure (floor, walls) outside the object boxes")
    return Scene(scene_id, structure, objects, rooms, floor_z)
