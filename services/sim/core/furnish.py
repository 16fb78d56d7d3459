"""Furniture by room kind, placed the way homes are furnished (against walls, around tables...).

Each room kind has an ordered list of :class:`Rule`; a rule places 0..n instances of a
category relative to the room (wall, corner, centre, wall-mounted) or to an object a
previous rule placed (beside, in front of, around, on top of). Two objects never
overlap in 3-D, nothing stands in front of a doorway, and free-standing objects keep a
walkway around them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon
from shapely.geometry import box as shapely_box

from services.sim.core.catalog import MOUNT_BASE_Z_M, RULES, SIZES, SQUARE, WALKWAY_M, Mode, Rule
from services.sim.core.layout import DOOR_HEIGHT_M, Door, Layout, Rect, Room, RoomKind
from services.sim.core.passage import ensure_passable
from services.sim.core.scene import OrientedBox

DOOR_CLEARANCE_M = 1.0
"""Floor kept free in front of a doorway, on both sides."""
DOOR_SIDE_CLEARANCE_M = 0.15


@dataclass(frozen=True)
class Placed:
    category: str
    box: OrientedBox
    room_index: int
    mounted: bool = False


def _sample_size(category: str, rng: np.random.Generator) -> tuple[float, float, float]:
    (w0, w1), (d0, d1), (h0, h1) = SIZES[category]
    w = float(rng.uniform(w0, w1))
    d = w if category in SQUARE and category != "clock" else float(rng.uniform(d0, d1))
    h = w if category == "clock" else float(rng.uniform(h0, h1))
    if category == "tv":
        h = w * 0.56 + 0.08
    return round(w, 3), round(d, 3), round(h, 3)


def _footprint(box: OrientedBox, grow_m: float = 0.0) -> Polygon:
    poly = Polygon(box.corners_xy())
    return poly.buffer(grow_m, join_style="mitre") if grow_m else poly


class RoomFurnisher:
    """Places one room's objects; ``taken`` holds every object of the house placed so far."""

    def __init__(self, layout: Layout, room: Room, taken: list[Placed], rng: np.random.Generator):
        self.room, self.taken, self.rng = room, taken, rng
        t = layout.wall_thickness_m / 2 + 0.01
        self.inner: Rect = room.rect.shrink(t)
        self.inner_poly = shapely_box(self.inner.x0, self.inner.y0, self.inner.x1, self.inner.y1)
        self.door_zones = [self._door_zone(layout, d) for d in layout.doors if room.index in (d.a, d.b)]

    def _door_zone(self, layout: Layout, door: Door) -> Polygon:
        """The floor in front of a doorway on both sides: kept free of furniture."""
        x, y = door.center_xy
        half = door.width_m / 2 + DOOR_SIDE_CLEARANCE_M
        if door.vertical:
            zone = shapely_box(x - DOOR_CLEARANCE_M, y - half, x + DOOR_CLEARANCE_M, y + half)
        else:
            zone = shapely_box(x - half, y - DOOR_CLEARANCE_M, x + half, y + DOOR_CLEARANCE_M)
        return zone.intersection(self.inner_poly.buffer(0.01))

    def fits(self, box: OrientedBox, walkway_m: float = 0.0, parent: Placed | None = None) -> bool:
        foot = _footprint(box)
        if not self.inner_poly.buffer(1e-3).contains(foot):
            return False
        if box.base_z_m < DOOR_HEIGHT_M and any(foot.intersects(z) for z in self.door_zones):
            return False
        if walkway_m and not self.inner_poly.buffer(-walkway_m).contains(foot):
            return False
        grown = _footprint(box, walkway_m) if walkway_m else foot
        for other in self.taken:
            if other is parent:
                continue
            overlap_z = box.base_z_m < other.box.top_z_m - 1e-3 and other.box.base_z_m < box.top_z_m - 1e-3
            near = grown if walkway_m and other.box.base_z_m < 0.05 else foot
            if overlap_z and near.intersects(_footprint(other.box)):
                return False
        return True

    # -- candidate poses ------------------------------------------------------
    def _against_wall(self, size: tuple[float, float, float], corner: bool, base_z: float) -> OrientedBox:
        w, d, _ = size
        r, side = self.inner, int(self.rng.integers(4))
        # side 0: south wall (front faces +y), 1: north, 2: west, 3: east
        lo, hi = (r.x0, r.x1) if side < 2 else (r.y0, r.y1)
        if hi - lo < w:
            along = (lo + hi) / 2
        elif corner:
            along = lo + w / 2 if self.rng.random() < 0.5 else hi - w / 2
        else:
            along = float(self.rng.uniform(lo + w / 2, hi - w / 2))
        off = d / 2 + 0.005
        centers = ((along, r.y0 + off), (along, r.y1 - off), (r.x0 + off, along), (r.x1 - off, along))
        yaws = (0.0, math.pi, -math.pi / 2, math.pi / 2)
        return OrientedBox(centers[side], yaws[side], size, base_z)

    def _relative(
        self,
        parent: OrientedBox,
        local_xy: tuple[float, float],
        yaw: float,
        size: tuple[float, float, float],
        base_z: float,
    ) -> OrientedBox:
        c, s = math.cos(parent.yaw_rad), math.sin(parent.yaw_rad)
        x = parent.center_xy[0] + c * local_xy[0] - s * local_xy[1]
        y = parent.center_xy[1] + s * local_xy[0] + c * local_xy[1]
        return OrientedBox((x, y), parent.yaw_rad + yaw, size, base_z)

    def candidates(
        self, rule: Rule, size: tuple[float, float, float], parent: Placed | None, tries: int = 40
    ) -> list[tuple[OrientedBox, float]]:
        """(box, walkway) candidates in the order to try them."""
        out: list[tuple[OrientedBox, float]] = []
        rng, (w, d, _) = self.rng, size
        for _ in range(tries):
            if rule.mode in (Mode.WALL, Mode.CORNER):
                out.append((self._against_wall(size, rule.mode == Mode.CORNER, 0.0), 0.0))
            elif rule.mode == Mode.WALLMOUNT:
                z0, z1 = MOUNT_BASE_Z_M[rule.category]
                out.append((self._against_wall(size, False, float(rng.uniform(z0, z1))), 0.0))
            elif rule.mode == Mode.CENTER:
                cx, cy = self.inner.center
                jx, jy = rng.uniform(-0.15, 0.15, size=2) * (self.inner.width, self.inner.depth)
                yaw = 0.0 if self.inner.width >= self.inner.depth else math.pi / 2
                out.append((OrientedBox((cx + jx, cy + jy), yaw, size), WALKWAY_M))
            elif parent is not None:
                pw, pd, _ph = parent.box.size_m
                if rule.mode == Mode.BESIDE:
                    sx = 1 if rng.random() < 0.5 else -1
                    local = (sx * (pw / 2 + w / 2 + 0.04), -pd / 2 + d / 2)
                    out.append((self._relative(parent.box, local, 0.0, size, 0.0), 0.0))
                elif rule.mode == Mode.FRONT:
                    faces_parent = rule.category == "chair"
                    gap = 0.05 if faces_parent else float(rng.uniform(0.35, 0.5))
                    local = (float(rng.uniform(-0.1, 0.1)) * pw, pd / 2 + gap + d / 2)
                    yaw = math.pi if faces_parent else 0.0
                    out.append((self._relative(parent.box, local, yaw, size, 0.0), 0.0))
                elif rule.mode == Mode.FACING:
                    out.extend(self._facing(parent, size))
                elif rule.mode == Mode.AROUND:
                    out.extend(self._around(parent, size))
                elif rule.mode == Mode.ON:
                    jx = float(rng.uniform(-1, 1)) * max(0.0, pw / 2 - w / 2 - 0.03)
                    jy = float(rng.uniform(-1, 1)) * max(0.0, pd / 2 - d / 2 - 0.03)
                    yaw = (
                        0.0
                        if rule.category in ("tv", "laptop", "microwave")
                        else float(rng.uniform(-0.5, 0.5))
                    )
                    out.append((self._relative(parent.box, (jx, jy), yaw, size, parent.box.top_z_m), 0.0))
        return out

    def _facing(self, parent: Placed, size: tuple[float, float, float]) -> list[tuple[OrientedBox, float]]:
        """Against the wall the parent faces (a media cabinet across from the couch)."""
        d = size[1]
        fx, fy = -math.sin(parent.box.yaw_rad), math.cos(parent.box.yaw_rad)
        px, py = parent.box.center_xy
        r = self.inner
        if abs(fx) > abs(fy):
            x = r.x1 - d / 2 - 0.005 if fx > 0 else r.x0 + d / 2 + 0.005
            return [(OrientedBox((x, py), parent.box.yaw_rad + math.pi, size), 0.0)]
        y = r.y1 - d / 2 - 0.005 if fy > 0 else r.y0 + d / 2 + 0.005
        return [(OrientedBox((px, y), parent.box.yaw_rad + math.pi, size), 0.0)]

    def _around(self, parent: Placed, size: tuple[float, float, float]) -> list[tuple[OrientedBox, float]]:
        pw, pd, _ = parent.box.size_m
        d = size[1]
        per_side = 2 if pw >= 1.4 else 1
        slots: list[tuple[tuple[float, float], float]] = []
        for i in range(per_side):
            x = (i - (per_side - 1) / 2) * pw / per_side
            slots.append(((x, pd / 2 + d / 2 - 0.08), math.pi))
            slots.append(((x, -pd / 2 - d / 2 + 0.08), 0.0))
        slots.append(((pw / 2 + d / 2 - 0.08, 0.0), math.pi / 2))
        slots.append(((-pw / 2 - d / 2 + 0.08, 0.0), -math.pi / 2))
        return [(self._relative(parent.box, xy, yaw, size, 0.0), 0.0) for xy, yaw in slots]

    # -- rules ----------------------------------------------------------------
    def apply(self, rule: Rule) -> list[Placed]:
        if self.rng.random() >= rule.probability:
            return []
        parents = [p for p in self.taken if p.room_index == self.room.index and p.category == rule.parent]
        if rule.parent is not None and not parents:
            return []
        count = int(self.rng.integers(rule.count[0], rule.count[1] + 1))
        placed: list[Placed] = []
        for _ in range(count):
            size = _sample_size(rule.category, self.rng)
            parent = parents[int(self.rng.integers(len(parents)))] if parents else None
            for box, walkway in self.candidates(rule, size, parent):
                if self.fits(box, walkway, parent if rule.mode in (Mode.ON, Mode.AROUND) else None):
                    item = Placed(rule.category, box, self.room.index, rule.mode == Mode.WALLMOUNT)
                    self.taken.append(item)
                    placed.append(item)
                    break
        return placed


def furnish(layout: Layout, rng: np.random.Generator) -> list[Placed]:
    """Every room's objects, room by room in layout order."""
    taken: list[Placed] = []
    has_dining_room = any(r.kind == RoomKind.DINING_ROOM for r in layout.rooms)
    for room in layout.rooms:
        furnisher = RoomFurnisher(layout, room, taken, rng)
        for rule in RULES[room.kind]:
            if room.kind == RoomKind.KITCHEN and rule.category == "dining table" and has_dining_room:
                continue
            if (
                rule.category == "tv"
                and rule.mode == Mode.WALLMOUNT
                and any(p.category == "tv" and p.room_index == room.index for p in taken)
            ):
                continue
            furnisher.apply(rule)
        ensure_passable(layout, room, taken)
    return taken
