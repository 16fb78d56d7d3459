"""A Gibson house map -> a 2.5D :class:`~services.sim.core.scene.Scene` (pure, deterministic).

- floor: one slab under every cell inside the wall outline;
- walls: one merged mesh of room height on the cells that are neither navigable nor
  object footprints, within :data:`WALL_BAND_M` of the floor; set back from the
  navigable floor by :data:`WALL_SETBACK_M` (2 cells: Gibson's navmesh was eroded by
  less than our agent's radius, and partitions between rooms leave gaps of only a few
  cells; at 0.18 m they vanished and agents saw goals through them) and from objects
  by :data:`OBJECT_CLEARANCE_M` where they lie within :data:`OBJECT_RING_M` of the
  floor (the ring the agent's radius leaves round each object stays open, but the
  partition behind a bed stays: removing every wall cell near an object opened holes
  through which agents saw goals in the next room); and, for every instance farther than
  that ring from the floor (but within :data:`SIGHT_MAX_GAP_M`), the lens of cells between it
  and the floor (within its gap + :data:`SIGHT_MARGIN_M` of both) stays open, so no goal is
  walled in: before, 47 of the 373 goal instances within 1 m of the floor in the 25 training
  houses (30% of potted plants, 23% of tvs, 7% of toilets) had no wall-free way to the floor;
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

from objnav.contracts.gibson import OBJNAV_CATEGORY, SEMEXP_CATEGORIES, scene_id_of
from services.sim.core import meshes
from services.sim.core.episode import stable_seed
from services.sim.core.meshes import RGB, Part
from services.sim.core.navgrid import GridFrame
from services.sim.core.scene import OrientedBox, Scene, SceneObject, merge_parts
from services.sim.gibson.housemap import HouseMap

WALL_HEIGHT_M = 2.6
WALL_SETBACK_M = 0.10
OBJECT_CLEARANCE_M = 0.25
OBJECT_RING_M = 0.25
WALL_BAND_M = 0.5
SIGHT_MAX_GAP_M = 1.0
"""Instances farther than this from the floor get no sight lens (the success radius is 1 m)."""
SIGHT_MARGIN_M = 0.10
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
BoolGrid = npt.NDArray[np.bool_]
FloatGrid = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GibsonGrids:
    """The map in navigation-grid orientation, padded: what the scene and the protocol share."""

    frame: GridFrame
    navigable: BoolGrid  # channel 0
    objects: BoolGrid  # (15, H, W)
    walls: BoolGrid
    floor: BoolGrid


def padded_grids(house: HouseMap) -> GibsonGrids:
    base = house.grid_frame()
    cs, p = base.cell_size_m, PAD_CELLS
    frame = GridFrame(
        base.x_min_m - p * cs, base.y_max_m + p * cs, (base.shape[0] + 2 * p, base.shape[1] + 2 * p), cs
    )
    nav = np.pad(house.to_grid(house.navigable_map), p)
    objects = np.pad(house.to_grid(house.objects_map), ((0, 0), (p, p), (p, p)))
    any_obj = objects.any(axis=0)
    occupied = nav | any_obj
    dist_nav = ndimage.distance_transform_edt(~nav) * cs
    dist_obj = ndimage.distance_transform_edt(~any_obj) * cs if any_obj.any() else np.full(nav.shape, np.inf)
    dist_occ = np.minimum(dist_nav, dist_obj)
    # the ring the agent's radius leaves between the floor and an object stays open; farther
    # from the floor (a partition behind a bed, say) a cell near an object is still wall
    object_ring = (dist_obj <= OBJECT_CLEARANCE_M) & (dist_nav <= OBJECT_RING_M)
    walls = ~occupied & (dist_nav > WALL_SETBACK_M) & ~object_ring & (dist_occ <= WALL_BAND_M)
    walls &= ~sight_lenses(objects, dist_nav, cs)
    floor = dist_occ <= WALL_BAND_M + cs
    return GibsonGrids(frame, nav, objects, walls, floor)


def sight_lenses(objects: BoolGrid, dist_nav_m: FloatGrid, cell_size_m: float) -> BoolGrid:
    """Cells to keep free of walls so every instance can be seen from the floor: for an
    instance whose footprint lies ``gap`` (> :data:`OBJECT_RING_M`, <= :data:`SIGHT_MAX_GAP_M`)
    from the navigable floor, the cells within ``gap`` + :data:`SIGHT_MARGIN_M` of both the
    instance and the floor. The wall behind the instance (farther from the floor) stays."""
    out = np.zeros(dist_nav_m.shape, bool)
    reach = math.ceil((SIGHT_MAX_GAP_M + SIGHT_MARGIN_M) / cell_size_m) + 1
    for channel in objects:
        labels, count = ndimage.label(channel, structure=np.ones((3, 3)))
        for box, index in zip(ndimage.find_objects(labels), range(1, count + 1), strict=True):
            r0, c0 = max(box[0].start - reach, 0), max(box[1].start - reach, 0)
            r1, c1 = box[0].stop + reach, box[1].stop + reach
            mask = labels[r0:r1, c0:c1] == index
            near = dist_nav_m[r0:r1, c0:c1]
            gap = float(near[mask].min())
            if gap <= OBJECT_RING_M or gap > SIGHT_MAX_GAP_M:
                continue
            limit = gap + SIGHT_MARGIN_M
            to_instance = ndimage.distance_transform_edt(~mask) * cell_size_m
            out[r0:r1, c0:c1] |= (to_instance <= limit) & (near <= limit)
    return out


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
    parts = []
    for poly in polys:
        mesh = trimesh.creation.extrude_polygon(poly, height)
        mesh.apply_translation((0, 0, z0))
        parts.append(mesh)
    merged = trimesh.util.concatenate(parts)
    assert isinstance(merged, trimesh.Trimesh)
    return merged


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
    for part in merge_parts(local):
        mesh = part.mesh.copy()
        mesh.apply_transform(box.transform())
        out.append(Part(mesh, part.rgb))
    return tuple(out)


def _objects(house: HouseMap, grids: GibsonGrids) -> tuple[list[SceneObject], list[Part]]:
    frame = grids.frame
    objects: list[SceneObject] = []
    supports: list[Part] = []
    tops = np.zeros(frame.shape)  # top height of the big objects, for small ones to stand on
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
            if category == "potted plant":  # the plant builder needs height >~ 0.9 x width
                height = min(PLANT_MAX_HEIGHT_M, max(height, w, d))
                w, d = min(w, height), min(d, height)
            box = OrientedBox(center, yaw, (w, d, height), base)
            rng = np.random.default_rng(stable_seed(house.house, house.floor, channel, k))
            objects.append(SceneObject(0, category, box, _instance_parts(category, box, rng)))
            if not spec.supported:
                tops[cells[:, 0], cells[:, 1]] = np.maximum(tops[cells[:, 0], cells[:, 1]], box.top_z_m)
    objects.sort(key=lambda o: (OBJNAV_NAMES.index(o.category), o.box.center_xy))
    numbered = [SceneObject(i + 1, o.category, o.box, o.parts) for i, o in enumerate(objects)]
    return numbered, supports


def build_scene(house: HouseMap, grids: GibsonGrids | None = None) -> Scene:
    """The scene of one floor: same map, same scene, on any machine."""
    grids = grids or padded_grids(house)
    frame = grids.frame
    wall_polys = mask_polygons(grids.walls, frame)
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
