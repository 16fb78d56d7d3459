"""Floor plans: rooms of typed kinds on a rectangular footprint, connected by doorways.

World frame: x east, y north, z up, metres; the footprint spans [0, width] x [0, depth].
The generator is pure and deterministic for a given ``numpy.random.Generator`` state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

WALL_THICKNESS_M = 0.10
WALL_HEIGHT_M = 2.60
DOOR_HEIGHT_M = 2.05
MIN_ROOM_SIDE_M = 2.4
HALLWAY_WIDTH_RANGE_M = (1.3, 1.7)
DOOR_WIDTH_RANGE_M = (0.85, 1.0)
OPENING_WIDTH_RANGE_M = (1.4, 2.2)
MIN_ROOMS, MAX_ROOMS = 5, 12
ROOM_AREA_RANGE_M2 = (15.0, 24.0)
HOUSE_AREA_RANGE_M2 = (105.0, 330.0)


class RoomKind(StrEnum):
    LIVING_ROOM = "living room"
    KITCHEN = "kitchen"
    DINING_ROOM = "dining room"
    BEDROOM = "bedroom"
    BATHROOM = "bathroom"
    OFFICE = "office"
    HALLWAY = "hallway"


@dataclass(frozen=True)
class Rect:
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.depth

    @property
    def center(self) -> tuple[float, float]:
        return (self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2

    def shrink(self, margin: float) -> Rect:
        return Rect(self.x0 + margin, self.y0 + margin, self.x1 - margin, self.y1 - margin)


@dataclass(frozen=True)
class Room:
    index: int
    kind: RoomKind
    rect: Rect


@dataclass(frozen=True)
class Door:
    """A gap in the wall between rooms ``a`` and ``b``; ``vertical``: the wall runs along y."""

    a: int
    b: int
    center_xy: tuple[float, float]
    width_m: float
    vertical: bool

    def cut(self, thickness_m: float) -> Rect:
        x, y = self.center_xy
        half_w, half_t = self.width_m / 2, thickness_m / 2 + 0.01
        if self.vertical:
            return Rect(x - half_t, y - half_w, x + half_t, y + half_w)
        return Rect(x - half_w, y - half_t, x + half_w, y + half_t)


@dataclass(frozen=True)
class Layout:
    footprint: Rect
    rooms: tuple[Room, ...]
    doors: tuple[Door, ...]
    wall_thickness_m: float = WALL_THICKNESS_M
    wall_height_m: float = WALL_HEIGHT_M


def _split(rect: Rect, rng: np.random.Generator, along_x: bool) -> tuple[Rect, Rect]:
    side = rect.width if along_x else rect.depth
    lo = max(MIN_ROOM_SIDE_M, 0.35 * side)
    cut = float(rng.uniform(lo, side - lo))
    if along_x:
        return Rect(rect.x0, rect.y0, rect.x0 + cut, rect.y1), Rect(rect.x0 + cut, rect.y0, rect.x1, rect.y1)
    return Rect(rect.x0, rect.y0, rect.x1, rect.y0 + cut), Rect(rect.x0, rect.y0 + cut, rect.x1, rect.y1)


def _partition(rect: Rect, count: int, rng: np.random.Generator) -> list[Rect]:
    """Binary space partition of ``rect`` into ``count`` rooms no thinner than MIN_ROOM_SIDE_M."""
    leaves = [rect]
    while len(leaves) < count:
        splittable = [r for r in leaves if max(r.width, r.depth) >= 2 * MIN_ROOM_SIDE_M]
        if not splittable:
            break
        leaf = max(splittable, key=lambda r: r.area)
        leaves.remove(leaf)
        leaves.extend(_split(leaf, rng, along_x=leaf.width >= leaf.depth))
    return leaves


def _shared_wall(a: Rect, b: Rect, eps: float = 1e-6) -> tuple[bool, float, float, float] | None:
    """(vertical, fixed coordinate, lo, hi) of the wall segment two rooms share, if any."""
    for x_a, x_b in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(x_a - x_b) < eps:
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > eps:
                return True, x_a, lo, hi
    for y_a, y_b in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(y_a - y_b) < eps:
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > eps:
                return False, y_a, lo, hi
    return None


def _make_door(a: Room, b: Room, rng: np.random.Generator, wide: bool) -> Door | None:
    wall = _shared_wall(a.rect, b.rect)
    if wall is None:
        return None
    vertical, fixed, lo, hi = wall
    clearance = 0.25 + WALL_THICKNESS_M
    room_w = OPENING_WIDTH_RANGE_M if wide else DOOR_WIDTH_RANGE_M
    width = min(float(rng.uniform(*room_w)), hi - lo - 2 * clearance)
    if width < DOOR_WIDTH_RANGE_M[0]:
        return None
    along = float(rng.uniform(lo + clearance + width / 2, hi - clearance - width / 2))
    center = (fixed, along) if vertical else (along, fixed)
    return Door(a.index, b.index, center, width, vertical)


def _kinds_for(count: int, rng: np.random.Generator) -> list[RoomKind]:
    """Room kinds by descending room size: living room first, bathrooms last."""
    k = RoomKind
    first = list(rng.permutation(np.array([k.DINING_ROOM, k.OFFICE, k.BEDROOM], dtype=object)))
    later = list(
        rng.permutation(np.array([k.BEDROOM, k.BATHROOM, k.BEDROOM, k.OFFICE, k.BEDROOM], dtype=object))
    )
    chosen = [k.KITCHEN, k.BEDROOM, *(first + later)[: max(0, count - 4)]]
    baths = [c for c in chosen if c == k.BATHROOM]
    middle = [c for c in chosen if c != k.BATHROOM]
    order = rng.permutation(len(middle))
    return [k.LIVING_ROOM] + [middle[i] for i in order] + [k.BATHROOM] + baths


def _plan_rects(rng: np.random.Generator) -> tuple[Rect, list[Rect], Rect | None]:
    count = int(rng.integers(MIN_ROOMS, MAX_ROOMS + 1))
    area = float(np.clip(count * rng.uniform(*ROOM_AREA_RANGE_M2), *HOUSE_AREA_RANGE_M2))
    hallway = count >= 7 and rng.random() < 0.85
    aspect = float(rng.uniform(1.15, 1.7))
    width = math.sqrt(area * aspect)
    depth = area / width
    footprint = Rect(0.0, 0.0, round(width, 2), round(depth, 2))
    if not hallway:
        return footprint, _partition(footprint, count, rng), None
    # A hallway runs east-west from a full-depth living area on the west end.
    hall_w = float(rng.uniform(*HALLWAY_WIDTH_RANGE_M))
    west = float(rng.uniform(0.28, 0.38)) * footprint.width
    hall_y0 = float(rng.uniform(0.42, 0.58)) * footprint.depth - hall_w / 2
    hall = Rect(west, hall_y0, footprint.x1, hall_y0 + hall_w)
    living = Rect(0.0, 0.0, west, footprint.y1)
    south = Rect(west, 0.0, footprint.x1, hall.y0)
    north = Rect(west, hall.y1, footprint.x1, footprint.y1)
    rest = count - 2
    n_south = rest // 2
    rects = [living, *_partition(south, n_south, rng), *_partition(north, rest - n_south, rng)]
    return footprint, rects, hall


def generate_layout(rng: np.random.Generator) -> Layout:
    footprint, rects, hall = _plan_rects(rng)
    order = sorted(range(len(rects)), key=lambda i: -rects[i].area)
    kinds = _kinds_for(len(rects), rng)
    assigned: dict[int, RoomKind] = {i: kinds[rank] for rank, i in enumerate(order)}
    rooms = [Room(i, assigned[i], r) for i, r in enumerate(rects)]
    if hall is not None:
        rooms.append(Room(len(rooms), RoomKind.HALLWAY, hall))
    return Layout(footprint, tuple(rooms), tuple(_connect(rooms, rng)))


def _connect(rooms: list[Room], rng: np.random.Generator) -> list[Door]:
    """Doors along a random spanning tree grown from the living room or hallway, plus open plans."""
    hubs = {RoomKind.HALLWAY: 0, RoomKind.LIVING_ROOM: 1}
    root = min(rooms, key=lambda r: hubs.get(r.kind, 9)).index
    connected, doors = {root}, []
    while len(connected) < len(rooms):
        options = []
        for room in rooms:
            if room.index in connected:
                continue
            for other in connected:
                if _shared_wall(room.rect, rooms[other].rect) is not None:
                    rank = hubs.get(rooms[other].kind, 5) + (
                        3 if rooms[other].kind == RoomKind.BATHROOM else 0
                    )
                    options.append((rank, float(rng.random()), room.index, other))
        placed = False
        for _, _, new, other in sorted(options):
            door = _make_door(rooms[new], rooms[other], rng, wide=False)
            if door is not None:
                doors.append(door)
                connected.add(new)
                placed = True
                break
        if not placed:
            raise ValueError("floor plan left a room without a doorway")
    social = {RoomKind.KITCHEN, RoomKind.DINING_ROOM, RoomKind.LIVING_ROOM}
    linked = {(d.a, d.b) for d in doors} | {(d.b, d.a) for d in doors}
    for a in rooms:
        for b in rooms:
            if (
                a.index < b.index
                and a.kind in social
                and b.kind in social
                and (a.index, b.index) not in linked
            ):
                door = _make_door(a, b, rng, wide=True) if rng.random() < 0.6 else None
                if door is not None:
                    doors.append(door)
    return doors
