"""A Gibson house map -> a 2.5D :class:`~services.sim.core.scene.Scene` (pure, deterministic).

- floor: one slab under every cell inside the wall outline;
- walls: one merged mesh of room height on the cells :func:`~services.sim.gibson.walls.wall_cells`
  picks (a band round the floor closed over its speckle, thin partitions closed, rings and lenses
  round objects left open: the rules and the audit that chose them are in :mod:`.walls`);
- objects: every 8-connected footprint of a category channel -> one instance of that
  category's procedural mesh, fitted to the footprint's minimum-area rectangle, its
  front (+y of :mod:`~services.sim.core.meshes`) turned towards the open floor, with a
  typical height; small items stand on the object below them or on a plain support.

Cell masks become polygons as the union of row runs of cells (exact cell coverage,
no degenerate one-cell contours), simplified, then extruded with trimesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
import trimesh
from scipy import ndimage
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union

from objnav.contracts.common import GOAL_CATEGORIES
from objnav.contracts.gibson import OBJNAV_CATEGORY, SEMEXP_CATEGORIES, scene_id_of
from objnav.grids import BoolGrid
from services.sim.core import meshes
from services.sim.core.episode import stable_seed
from services.sim.core.meshes import RGB, Part
from services.sim.core.navgrid import GridFrame
from services.sim.core.scene import OrientedBox, Scene, SceneObject, merge_parts
from services.sim.gibson.housemap import HouseMap
from services.sim.gibson.overlaps import BURIED_SHARE, SOLID_CATEGORIES, trim_around
from services.sim.gibson.walls import WALL_SETBACK_M, wall_cells

WALL_HEIGHT_M = 2.6
WALL_BAND_M = 0.5
PAD_CELLS = 14
"""Cells added round the map so walls at its border fit in the grid."""
FLOOR_THICKNESS_M = 0.02
CEILING_THICKNESS_M = 0.05
SIMPLIFY_M = 0.04
FLOOR_RGB: RGB = (150, 118, 86)
WALL_RGB: RGB = (222, 218, 206)
CEILING_RGB: RGB = (244, 244, 240)
SUPPORT_RGB: RGB = (128, 96, 70)
FRONT_SEARCH_M = 1.5
PLANT_MAX_HEIGHT_M = 2.2
COUNTER_MAX_M = 1.0
"""A plant stands on solid furniture up to this high (a sink's counter; not a refrigerator)."""


@dataclass(frozen=True)
class CategorySpec:
    height_m: float
    base_m: float = 0.0
    min_side_m: float = 0.1
    builder: str | None = None  # default: the category itself
    supported: bool = False  # stands on the object below it, or on a plain support box


SPECS: dict[str, CategorySpec] = {
    "chair": CategorySpec(0.9, min_side_m=0.35),
    "couch": CategorySpec(0.85, min_side_m=0.6),
    "potted plant": CategorySpec(0.9, min_side_m=0.2),
    "bed": CategorySpec(0.6, min_side_m=0.8),
    "toilet": CategorySpec(0.75, min_side_m=0.35),
    "tv": CategorySpec(0.65, base_m=0.45, min_side_m=0.1, supported=True),
    "dining table": CategorySpec(0.75, min_side_m=0.4),
    "oven": CategorySpec(0.9, min_side_m=0.5),
    "sink": CategorySpec(0.9, min_side_m=0.4),
    "refrigerator": CategorySpec(1.8, min_side_m=0.5),
    "book": CategorySpec(0.22, base_m=0.75, min_side_m=0.05, supported=True),
    "clock": CategorySpec(0.3, base_m=1.6, min_side_m=0.05),
    "vase": CategorySpec(0.3, base_m=0.75, min_side_m=0.08, supported=True),
    "cup": CategorySpec(0.1, base_m=0.75, min_side_m=0.06, builder="vase", supported=True),
    "bottle": CategorySpec(0.25, base_m=0.75, min_side_m=0.06, builder="vase", supported=True),
}
OBJNAV_NAMES: tuple[str, ...] = tuple(OBJNAV_CATEGORY.get(c, c) for c in SEMEXP_CATEGORIES)
"""Channel 1 + i holds the objnav category ``OBJNAV_NAMES[i]``."""


@dataclass(frozen=True)
class GibsonGrids:
    """The map in navigation-grid orientation, padded: what the scene and the protocol share."""

    frame: GridFrame
    navigable: BoolGrid  # channel 0
    objects: BoolGrid  # (15, H, W)
    walls: BoolGrid
    floor: BoolGrid
    partitions: BoolGrid  # thin walls between rooms a few cells apart (rendered; see walls.py)


def padded_grids(
    house: HouseMap, close_partitions: bool = False, wall_setback_m: float = WALL_SETBACK_M
) -> GibsonGrids:
    base = house.grid_frame()
    cs, p = base.cell_size_m, PAD_CELLS
    frame = GridFrame(
        base.x_min_m - p * cs, base.y_max_m + p * cs, (base.shape[0] + 2 * p, base.shape[1] + 2 * p), cs
    )
    nav = np.pad(house.to_grid(house.navigable_map), p)
    objects = np.pad(house.to_grid(house.objects_map), ((0, 0), (p, p), (p, p)))
    any_obj = objects.any(axis=0)
    dist_occ = ndimage.distance_transform_edt(~(nav | any_obj)) * cs
    walls, partitions = wall_cells(nav, objects, cs, close_partitions, wall_setback_m)
    floor = (dist_occ <= WALL_BAND_M + cs) | walls | partitions
    return GibsonGrids(frame, nav, objects, walls, floor, partitions)


def mask_polygons(mask: BoolGrid, frame: GridFrame, simplify_m: float = SIMPLIFY_M) -> list[Polygon]:
    """World-frame polygons covering exactly the mask's cells (then simplified)."""
    cs = frame.cell_size_m
    boxes = []
    padded = np.pad(mask.astype(np.int8), ((0, 0), (1, 1)))
    edges = np.diff(padded, axis=1)
    for row in np.flatnonzero(mask.any(axis=1)):
        starts, stops = np.flatnonzero(edges[row] == 1), np.flatnonzero(edges[row] == -1)
        y_top = frame.y_max_m - row * cs
        for c0, c1 in zip(starts, stops, strict=True):
            boxes.append(shapely_box(frame.x_min_m + c0 * cs, y_top - cs, frame.x_min_m + c1 * cs, y_top))
    if not boxes:
        return []
    union = unary_union(boxes).simplify(simplify_m, preserve_topology=True)
    polys = list(union.geoms) if isinstance(union, MultiPolygon) else [union]
    return [p for p in polys if isinstance(p, Polygon) and p.area > cs * cs / 2]


def _extrude(polys: list[Polygon], z0: float, height: float) -> trimesh.Trimesh:
    """One prism mesh of every polygon: their triangulations side by side, extruded in one call
    (one mesh per polygon took most of a large house's build: Lindenwood has 1,235 wall pieces).
    The triangles are those of extruding each polygon alone; no vertex is shared between pieces."""
    vertices, faces, offset = [], [], 0
    for poly in polys:
        v, f = trimesh.creation.triangulate_polygon(poly)
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    mesh = trimesh.creation.extrude_triangulation(
        np.concatenate(vertices), np.concatenate(faces), height, process=False
    )
    mesh.apply_translation((0, 0, z0))
    return mesh


def _fit_box(
    cells: npt.NDArray[np.int64], frame: GridFrame
) -> tuple[tuple[float, float], float, float, float]:
    """Minimum-area rectangle of (N, 2) (row, col) cells -> centre xy, yaw, width, depth (m)."""
    cs = frame.cell_size_m
    corners = np.concatenate([cells + d for d in ((0, 0), (0, 1), (1, 0), (1, 1))]).astype(np.float32)
    (cc, cr), (w_px, h_px), angle_deg = cv2.minAreaRect(corners[:, ::-1].copy())
    x = frame.x_min_m + cc * cs
    y = frame.y_max_m - cr * cs
    # pixel axes: +col = +x, +row = -y; an angle in pixel space is mirrored in the world
    return (float(x), float(y)), -math.radians(angle_deg), float(w_px * cs), float(h_px * cs)


def _face_open_floor(
    center_xy: tuple[float, float], yaw: float, w: float, d: float, nav: BoolGrid, frame: GridFrame
) -> tuple[float, float, float]:
    """Of the four quarter turns, the one whose +y (the object's front) points at the
    navigable floor near the object; width and depth swap on odd turns."""
    row, col = frame.cell_of(*center_xy)
    r = int(FRONT_SEARCH_M / frame.cell_size_m)
    r0, c0 = max(0, row - r), max(0, col - r)
    near = np.argwhere(nav[r0 : row + r + 1, c0 : col + r + 1])
    if len(near) == 0:
        return yaw, w, d
    xs = frame.x_min_m + (near[:, 1] + c0 + 0.5) * frame.cell_size_m
    ys = frame.y_max_m - (near[:, 0] + r0 + 0.5) * frame.cell_size_m
    towards = np.array([xs.mean() - center_xy[0], ys.mean() - center_xy[1]])
    best = max(
        range(4),
        key=lambda k: float(
            np.dot(towards, (-math.sin(yaw + k * math.pi / 2), math.cos(yaw + k * math.pi / 2)))
        ),
    )
    return yaw + best * math.pi / 2, (d if best % 2 else w), (w if best % 2 else d)


def _instance_parts(category: str, box: OrientedBox, rng: np.random.Generator) -> tuple[Part, ...]:
    spec = SPECS[category]
    name = spec.builder or category
    local = (
        meshes.tv(box.size_m, rng, pedestal=True) if name == "tv" else meshes.BUILDERS[name](box.size_m, rng)
    )
    out = []
    for part in merge_parts(local):  # fresh meshes of this object alone: moved in place
        part.mesh.apply_transform(box.transform())
        out.append(part)
    return tuple(out)


def _cell_points(cells: npt.NDArray[np.int64], frame: GridFrame) -> npt.NDArray[np.float64]:
    """(N, 3) world points at the centres of (N, 2) (row, col) cells, on the floor."""
    cs = frame.cell_size_m
    xs = frame.x_min_m + (cells[:, 1] + 0.5) * cs
    ys = frame.y_max_m - (cells[:, 0] + 0.5) * cs
    return np.stack([xs, ys, np.zeros(len(cells))], axis=1)


def _objects(house: HouseMap, grids: GibsonGrids) -> tuple[list[SceneObject], list[Part]]:
    frame = grids.frame
    objects: list[SceneObject] = []
    supports: list[Part] = []
    tops = np.zeros(frame.shape)  # top height of the big objects, for small ones to stand on
    goal_boxes: list[OrientedBox] = []  # built first (channel order): solid furniture is cut round them
    solid_top = np.zeros(frame.shape)  # a plant whose footprint lies in solid furniture's stands on it
    for channel, category in enumerate(OBJNAV_NAMES):
        if category in SOLID_CATEGORIES:
            mask = grids.objects[channel]
            solid_top[mask] = np.maximum(solid_top[mask], SPECS[category].height_m)
    order = sorted(range(len(OBJNAV_NAMES)), key=lambda i: SPECS[OBJNAV_NAMES[i]].supported)
    for channel in order:
        category = OBJNAV_NAMES[channel]
        spec = SPECS[category]
        labels, count = ndimage.label(grids.objects[channel], structure=np.ones((3, 3)))
        for k in range(1, count + 1):
            cells = np.argwhere(labels == k)
            center, yaw, w, d = _fit_box(cells, frame)
            yaw, w, d = _face_open_floor(center, yaw, w, d, grids.navigable, frame)
            w, d = max(w, spec.min_side_m), max(d, spec.min_side_m)
            base = spec.base_m
            if spec.supported:
                below = float(tops[cells[:, 0], cells[:, 1]].max())
                if below > 0:
                    base = below
                else:
                    support = OrientedBox(center, yaw, (w, d, base))
                    mesh = trimesh.creation.box(extents=(w, d, base))
                    mesh.apply_translation((0, 0, base / 2))
                    mesh.apply_transform(support.transform())
                    supports.append(Part(mesh, SUPPORT_RGB))
            height = spec.height_m
            under_solid = solid_top[cells[:, 0], cells[:, 1]]
            on_furniture = (
                category == "potted plant"
                and float((under_solid > 0).mean()) > BURIED_SHARE
                and float(under_solid.max()) <= COUNTER_MAX_M
            )
            if on_furniture:  # e.g. a plant on a sink's counter
                base = float(under_solid.max())
            if category == "potted plant":  # the plant builder needs height >~ 0.9 x width
                height = min(PLANT_MAX_HEIGHT_M, max(height, w, d))
                w, d = min(w, height), min(d, height)
            box = OrientedBox(center, yaw, (w, d, height), base)
            if category in SOLID_CATEGORIES:
                trimmed = trim_around(box, goal_boxes, spec.min_side_m)
                if trimmed is None:
                    continue
                box = trimmed
            elif category in GOAL_CATEGORIES and not on_furniture:
                goal_boxes.append(box)
            rng = np.random.default_rng(stable_seed(house.house, house.floor, channel, k))
            objects.append(SceneObject(0, category, box, _instance_parts(category, box, rng)))
            if not spec.supported:
                under = box.contains(_cell_points(cells, frame))
                rows, cols = cells[under, 0], cells[under, 1]
                tops[rows, cols] = np.maximum(tops[rows, cols], box.top_z_m)
    objects.sort(key=lambda o: (OBJNAV_NAMES.index(o.category), o.box.center_xy))
    numbered = [SceneObject(i + 1, o.category, o.box, o.parts) for i, o in enumerate(objects)]
    return numbered, supports


def build_scene(house: HouseMap, grids: GibsonGrids | None = None) -> Scene:
    """The scene of one floor: same map, same scene, on any machine."""
    grids = grids or padded_grids(house)
    frame = grids.frame
    wall_polys = mask_polygons(grids.walls | grids.partitions, frame)
    # floor and ceiling: one slab each over the floor's bounding box (the walls enclose the
    # house, and navigation reads the map, not these triangles): 12 triangles instead of thousands
    rows, cols = np.nonzero(grids.floor)
    x0, y1 = frame.x_min_m + cols.min() * frame.cell_size_m, frame.y_max_m - rows.min() * frame.cell_size_m
    x1, y0 = (
        frame.x_min_m + (cols.max() + 1) * frame.cell_size_m,
        frame.y_max_m - (rows.max() + 1) * frame.cell_size_m,
    )
    slab = [shapely_box(x0, y0, x1, y1)]
    structure = [Part(_extrude(slab, -FLOOR_THICKNESS_M, FLOOR_THICKNESS_M), FLOOR_RGB)]
    if wall_polys:
        structure.append(Part(_extrude(wall_polys, 0.0, WALL_HEIGHT_M), WALL_RGB))
    structure.append(Part(_extrude(slab, WALL_HEIGHT_M, CEILING_THICKNESS_M), CEILING_RGB))
    objects, supports = _objects(house, grids)
    wall_xy = [np.asarray(p.exterior.coords) for p in wall_polys]
    return Scene(
        scene_id_of(house.house, house.floor), merge_parts(structure + supports), objects, [], 0.0, wall_xy
    )
