"""Procedural houses: ``procgen:<seed>`` -> a furnished :class:`~.scene.Scene` (pure, deterministic)."""

from __future__ import annotations

import numpy as np
import trimesh
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry import box as shapely_box
from shapely.ops import unary_union

from services.sim.core import meshes
from services.sim.core.furnish import Placed, furnish
from services.sim.core.layout import DOOR_HEIGHT_M, Layout, RoomKind, generate_layout
from services.sim.core.meshes import RGB, Part
from services.sim.core.scene import PROCGEN_PREFIX, Scene, SceneObject, SceneRoom, merge_parts

MAX_SEED = 2**31 - 1
FLOOR_THICKNESS_M = 0.02
CEILING_THICKNESS_M = 0.05
FLOOR_RGB: dict[RoomKind, tuple[RGB, ...]] = {
    RoomKind.LIVING_ROOM: ((160, 120, 80), (140, 100, 70), (175, 140, 100)),
    RoomKind.BEDROOM: ((150, 115, 80), (120, 100, 90), (165, 150, 135)),
    RoomKind.OFFICE: ((120, 95, 70), (110, 110, 115)),
    RoomKind.DINING_ROOM: ((155, 110, 75), (130, 95, 65)),
    RoomKind.KITCHEN: ((200, 200, 195), (170, 165, 155), (90, 90, 95)),
    RoomKind.BATHROOM: ((215, 220, 225), (180, 195, 205)),
    RoomKind.HALLWAY: ((145, 110, 80), (170, 160, 150)),
}
WALL_RGB: tuple[RGB, ...] = ((226, 220, 205), (215, 222, 226), (232, 226, 214), (210, 214, 200))


def parse_seed(scene_id: str) -> int:
    """The seed of ``procgen:<seed>``; raises ValueError for anything else."""
    if not scene_id.startswith(PROCGEN_PREFIX):
        raise ValueError(f"not a procgen scene id: {scene_id!r}")
    text = scene_id[len(PROCGEN_PREFIX) :]
    if not text.isdigit() or int(text) > MAX_SEED:
        raise ValueError(f"procgen seed must be an integer 0..{MAX_SEED}, got {text!r}")
    return int(text)


def wall_polygons(layout: Layout) -> list[Polygon]:
    """Wall footprints: the outline grown by half a wall, minus room interiors and doorways."""
    half = layout.wall_thickness_m / 2
    f = layout.footprint
    outline = shapely_box(f.x0 - half, f.y0 - half, f.x1 + half, f.y1 + half)
    interiors = unary_union([shapely_box(*r.rect.shrink(half).__dict__.values()) for r in layout.rooms])
    doors = unary_union(
        [shapely_box(*d.cut(layout.wall_thickness_m).__dict__.values()) for d in layout.doors]
    )
    walls = outline.difference(interiors).difference(doors)
    polys = list(walls.geoms) if isinstance(walls, MultiPolygon) else [walls]
    return [p for p in polys if p.area > 1e-4]


def _structure(layout: Layout, rng: np.random.Generator) -> tuple[list[Part], list[Polygon]]:
    polys = wall_polygons(layout)
    wall_rgb = WALL_RGB[int(rng.integers(len(WALL_RGB)))]
    walls = [trimesh.creation.extrude_polygon(p, layout.wall_height_m) for p in polys]
    t = layout.wall_thickness_m
    for door in layout.doors:
        cut = door.cut(t)
        lintel_h = layout.wall_height_m - DOOR_HEIGHT_M
        size = (cut.x1 - cut.x0, cut.y1 - cut.y0, lintel_h)
        walls.append(meshes.box(size, (*cut.center, DOOR_HEIGHT_M + lintel_h / 2), wall_rgb).mesh)
    parts = [Part(trimesh.util.concatenate(walls), wall_rgb)]
    for room in layout.rooms:
        palette = FLOOR_RGB[room.kind]
        r = room.rect
        size = (r.width, r.depth, FLOOR_THICKNESS_M)
        parts.append(
            meshes.box(size, (*r.center, -FLOOR_THICKNESS_M / 2), palette[int(rng.integers(len(palette)))])
        )
    f = layout.footprint
    ceiling = (f.width + t, f.depth + t, CEILING_THICKNESS_M)
    parts.append(
        meshes.box(ceiling, (*f.center, layout.wall_height_m + CEILING_THICKNESS_M / 2), (245, 245, 242))
    )
    return merge_parts(parts), polys


def _object_parts(item: Placed, rng: np.random.Generator) -> tuple[Part, ...]:
    if item.category == "tv":
        local = meshes.tv(item.box.size_m, rng, pedestal=not item.mounted)
    else:
        local = meshes.BUILDERS[item.category](item.box.size_m, rng)
    transform = item.box.transform()
    world = []
    for part in merge_parts(local):
        mesh = part.mesh.copy()
        mesh.apply_transform(transform)
        world.append(Part(mesh, part.rgb))
    return tuple(world)


def plan_house(seed: int) -> tuple[Layout, list[Placed], np.random.Generator]:
    """Floor plan and furniture of ``procgen:<seed>`` without meshes (cheap), and the generator
    state that :func:`generate_house` goes on with."""
    rng = np.random.default_rng([seed, 0x0B1A])
    layout = generate_layout(rng)
    return layout, furnish(layout, rng), rng


def generate_house(seed: int) -> Scene:
    """The house of ``procgen:<seed>``: same seed, same house, on any machine."""
    layout, placed, rng = plan_house(seed)
    structure, polys = _structure(layout, rng)
    objects = [
        SceneObject(i + 1, item.category, item.box, _object_parts(item, rng), item.room_index)
        for i, item in enumerate(placed)
    ]
    rooms = [
        SceneRoom(
            r.index,
            r.kind.value,
            ((r.rect.x0, r.rect.y0), (r.rect.x1, r.rect.y0), (r.rect.x1, r.rect.y1), (r.rect.x0, r.rect.y1)),
        )
        for r in layout.rooms
    ]
    wall_xy = [np.asarray(p.exterior.coords) for p in polys]
    return Scene(f"{PROCGEN_PREFIX}{seed}", structure, objects, rooms, 0.0, wall_xy)
