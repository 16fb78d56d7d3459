"""Walkways: a room's doorways must stay connected for the agent after it is furnished."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage
from shapely import contains_xy
from shapely.geometry import Polygon

from services.sim.core.layout import Layout, Room

if TYPE_CHECKING:
    from services.sim.core.furnish import Placed


PASSAGE_CELL_M = 0.05
AGENT_CLEARANCE_M = 0.20  # agent radius (0.18 m) and a margin for the navigable grid's rounding
MIN_ROOM_FREE_M2 = 1.0


def _door_points(layout: Layout, room: Room) -> list[tuple[float, float]]:
    """A point 0.35 m inside the room in front of each of its doorways."""
    points = []
    cx, cy = room.rect.center
    for door in layout.doors:
        if room.index not in (door.a, door.b):
            continue
        x, y = door.center_xy
        if door.vertical:
            x += 0.35 if cx > x else -0.35
        else:
            y += 0.35 if cy > y else -0.35
        points.append((x, y))
    return points


def room_passable(layout: Layout, room: Room, items: list[Placed]) -> bool:
    """Whether an agent can walk between all the room's doorways, with floor room to spare."""
    inner = room.rect.shrink(layout.wall_thickness_m / 2)
    cols = max(1, int(inner.width / PASSAGE_CELL_M))
    rows = max(1, int(inner.depth / PASSAGE_CELL_M))
    xs = inner.x0 + (np.arange(cols) + 0.5) * PASSAGE_CELL_M
    ys = inner.y0 + (np.arange(rows) + 0.5) * PASSAGE_CELL_M
    gx, gy = np.meshgrid(xs, ys)
    free = np.ones((rows, cols), bool)
    for item in items:
        if item.box.base_z_m >= 0.88:
            continue
        poly = Polygon(item.box.corners_xy())
        x0, y0, x1, y1 = poly.bounds
        sel = (gx >= x0) & (gx <= x1) & (gy >= y0) & (gy <= y1)
        if sel.any():
            free[sel] &= ~contains_xy(poly, gx[sel], gy[sel])
    padded = np.pad(free, 1, constant_values=False)
    walkable = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * PASSAGE_CELL_M > AGENT_CLEARANCE_M
    labels, _ = ndimage.label(walkable)
    seen = set()
    for x, y in _door_points(layout, room):
        r = min(rows - 1, max(0, int((y - inner.y0) / PASSAGE_CELL_M)))
        c = min(cols - 1, max(0, int((x - inner.x0) / PASSAGE_CELL_M)))
        window = labels[max(0, r - 2) : r + 3, max(0, c - 2) : c + 3]
        found = set(window[window > 0].tolist())
        if not found:
            return False
        seen.add(max(found, key=lambda k: int((labels == k).sum())))
    if len(seen) > 1:
        return False
    area = (
        (labels == next(iter(seen))).sum() * PASSAGE_CELL_M**2 if seen else walkable.sum() * PASSAGE_CELL_M**2
    )
    return bool(area >= MIN_ROOM_FREE_M2)


def ensure_passable(layout: Layout, room: Room, taken: list[Placed]) -> None:
    """Remove the room's latest floor objects (and what stands on them) until it is passable."""
    while True:
        mine = [p for p in taken if p.room_index == room.index]
        if room_passable(layout, room, mine):
            return
        floor_items = [p for p in mine if p.box.base_z_m < 0.05 and not p.mounted]
        if not floor_items:
            return
        victim = floor_items[-1]
        taken.remove(victim)
        for child in [p for p in mine if p.box.base_z_m > 0.05 and not p.mounted]:
            if Polygon(child.box.corners_xy()).intersects(Polygon(victim.box.corners_xy())):
                taken.remove(child)
