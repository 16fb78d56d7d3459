"""A scene: static structure, object instances with categories and oriented boxes, and rooms.

Procedural houses (:mod:`.procgen`) and mesh files (:mod:`.meshfile`) both produce a
:class:`Scene`; everything downstream (navigation grid, renderer, metrics, top-down
picture) reads only this type. World frame: x, y on the floor, z up, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import trimesh

from services.sim.core.meshes import RGB, Part

PROCGEN_PREFIX = "procgen:"
FILE_PREFIX = "file:"


@dataclass(frozen=True)
class OrientedBox:
    """A box standing on ``base_z_m``: centre (x, y), yaw about +z, extents (width, depth, height)."""

    center_xy: tuple[float, float]
    yaw_rad: float
    size_m: tuple[float, float, float]
    base_z_m: float = 0.0

    @property
    def top_z_m(self) -> float:
        return self.base_z_m + self.size_m[2]

    def corners_xy(self) -> npt.NDArray[np.float64]:
        """(4, 2) footprint corners, counter-clockwise."""
        half_w, half_d = self.size_m[0] / 2, self.size_m[1] / 2
        local = np.array([[-half_w, -half_d], [half_w, -half_d], [half_w, half_d], [-half_w, half_d]])
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        rot = np.array([[c, -s], [s, c]])
        corners: npt.NDArray[np.float64] = local @ rot.T + np.asarray(self.center_xy)
        return corners

    def transform(self) -> npt.NDArray[np.float64]:
        """4x4 local-to-world transform (local origin: footprint centre on the base)."""
        rotation = trimesh.transformations.rotation_matrix(self.yaw_rad, (0, 0, 1))
        t: npt.NDArray[np.float64] = np.asarray(rotation)
        t[:3, 3] = (self.center_xy[0], self.center_xy[1], self.base_z_m)
        return t

    def contains(self, points: npt.NDArray[np.float64], margin_m: float = 0.0) -> npt.NDArray[np.bool_]:
        """Which (N, 3) world points lie inside the box grown by ``margin_m``."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        dx, dy = points[:, 0] - self.center_xy[0], points[:, 1] - self.center_xy[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        w, d, h = self.size_m
        return (
            (np.abs(lx) <= w / 2 + margin_m)
            & (np.abs(ly) <= d / 2 + margin_m)
            & (points[:, 2] >= self.base_z_m - margin_m)
            & (points[:, 2] <= self.base_z_m + h + margin_m)
        )


@dataclass(frozen=True)
class SceneObject:
    instance_id: int
    category: str
    box: OrientedBox
    parts: tuple[Part, ...]
    room_index: int | None = None


@dataclass(frozen=True)
class SceneRoom:
    index: int
    kind: str
    polygon_xy: tuple[tuple[float, float], ...]

    @property
    def area_m2(self) -> float:
        pts = np.asarray(self.polygon_xy)
        x, y = pts[:, 0], pts[:, 1]
        return float(abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))) / 2)


@dataclass
class Scene:
    """``structure``: walls, floors, ceilings (no instance id); ``objects``: ids from 1."""

    scene_id: str
    structure: list[Part]
    objects: list[SceneObject]
    rooms: list[SceneRoom] = field(default_factory=list)
    floor_z_m: float = 0.0
    wall_polygons_xy: list[npt.NDArray[np.float64]] = field(default_factory=list)
    task: Any = None
    """A scene-specific protocol (e.g. :class:`services.sim.gibson.protocol.GibsonTask`): its own
    navigation grid, goal fields, starts and metrics; None: the default ones."""

    def categories(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for obj in self.objects:
            counts[obj.category] = counts.get(obj.category, 0) + 1
        return dict(sorted(counts.items()))

    def instances_of(self, category: str) -> list[SceneObject]:
        return [o for o in self.objects if o.category == category]

    def bounds_xy(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of all geometry."""
        verts = np.concatenate(
            [p.mesh.vertices for p in self.structure]
            + [p.mesh.vertices for o in self.objects for p in o.parts]
        )
        lo, hi = verts[:, :2].min(axis=0), verts[:, :2].max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def merge_parts(parts: list[Part]) -> list[Part]:
    """One mesh per colour: fewer draw calls, same picture."""
    by_colour: dict[RGB, list[trimesh.Trimesh]] = {}
    for part in parts:
        by_colour.setdefault(part.rgb, []).append(part.mesh)
    return [Part(trimesh.util.concatenate(meshes), rgb) for rgb, meshes in by_colour.items()]
