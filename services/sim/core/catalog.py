"""What furnishes each room kind (rules in placement order) and the size range of each category."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from services.sim.core.layout import RoomKind

Range = tuple[float, float]


class Mode(StrEnum):
    WALL = "wall"
    CORNER = "corner"
    CENTER = "center"
    WALLMOUNT = "wallmount"
    BESIDE = "beside"
    FRONT = "front"
    FACING = "facing"
    AROUND = "around"
    ON = "on"


@dataclass(frozen=True)
class Rule:
    category: str
    mode: Mode
    probability: float = 1.0
    count: tuple[int, int] = (1, 1)
    parent: str | None = None


SIZES: dict[str, tuple[Range, Range, Range]] = {
    "chair": ((0.42, 0.5), (0.45, 0.52), (0.85, 1.0)),
    "couch": ((1.7, 2.3), (0.85, 0.95), (0.8, 0.9)),
    "potted plant": ((0.35, 0.6), (0.35, 0.6), (0.6, 1.4)),
    "bed": ((1.4, 1.8), (2.0, 2.15), (0.9, 1.1)),
    "toilet": ((0.38, 0.42), (0.65, 0.72), (0.75, 0.8)),
    "tv": ((0.9, 1.4), (0.25, 0.3), (0.58, 0.86)),
    "dining table": ((1.2, 1.8), (0.8, 1.0), (0.74, 0.76)),
    "coffee table": ((0.9, 1.2), (0.5, 0.65), (0.4, 0.45)),
    "desk": ((1.1, 1.5), (0.6, 0.7), (0.73, 0.76)),
    "cabinet": ((0.8, 1.6), (0.4, 0.5), (0.5, 0.9)),
    "sink": ((0.6, 0.9), (0.5, 0.6), (0.85, 0.9)),
    "refrigerator": ((0.65, 0.8), (0.65, 0.72), (1.7, 1.9)),
    "oven": ((0.6, 0.6), (0.6, 0.6), (0.88, 0.9)),
    "microwave": ((0.45, 0.55), (0.35, 0.4), (0.28, 0.32)),
    "laptop": ((0.3, 0.36), (0.22, 0.25), (0.24, 0.26)),
    "book": ((0.15, 0.24), (0.12, 0.17), (0.03, 0.05)),
    "clock": ((0.25, 0.35), (0.04, 0.05), (0.25, 0.35)),
    "vase": ((0.12, 0.18), (0.12, 0.18), (0.25, 0.4)),
    "bench": ((1.0, 1.4), (0.35, 0.4), (0.44, 0.46)),
    "nightstand": ((0.4, 0.5), (0.35, 0.45), (0.5, 0.6)),
    "wardrobe": ((1.0, 1.8), (0.55, 0.6), (1.9, 2.1)),
    "bathtub": ((1.5, 1.7), (0.7, 0.8), (0.55, 0.58)),
    "bookshelf": ((0.8, 1.2), (0.3, 0.35), (1.6, 2.0)),
}
SQUARE = {"potted plant", "vase", "clock"}
MOUNT_BASE_Z_M = {"clock": (1.6, 1.85), "tv": (1.0, 1.2)}
WALKWAY_M = 0.6
K = RoomKind
RULES: dict[RoomKind, tuple[Rule, ...]] = {
    K.LIVING_ROOM: (
        Rule("couch", Mode.WALL),
        Rule("cabinet", Mode.FACING, 0.7, parent="couch"),
        Rule("tv", Mode.ON, parent="cabinet"),
        Rule("tv", Mode.WALLMOUNT, 0.9),
        Rule("coffee table", Mode.FRONT, 0.85, parent="couch"),
        Rule("chair", Mode.WALL, 0.5, (1, 2)),
        Rule("potted plant", Mode.CORNER, 0.85, (1, 2)),
        Rule("bookshelf", Mode.WALL, 0.4),
        Rule("clock", Mode.WALLMOUNT, 0.3),
        Rule("book", Mode.ON, 0.4, parent="coffee table"),
        Rule("vase", Mode.ON, 0.3, parent="coffee table"),
    ),
    K.KITCHEN: (
        Rule("refrigerator", Mode.CORNER),
        Rule("sink", Mode.WALL),
        Rule("oven", Mode.WALL),
        Rule("cabinet", Mode.WALL, 0.8, (1, 2)),
        Rule("microwave", Mode.ON, 0.7, parent="cabinet"),
        Rule("dining table", Mode.CENTER, 0.45),
        Rule("chair", Mode.AROUND, 1.0, (2, 4), "dining table"),
        Rule("potted plant", Mode.CORNER, 0.2),
        Rule("clock", Mode.WALLMOUNT, 0.4),
        Rule("vase", Mode.ON, 0.2, parent="dining table"),
    ),
    K.DINING_ROOM: (
        Rule("dining table", Mode.CENTER),
        Rule("chair", Mode.AROUND, 1.0, (4, 6), "dining table"),
        Rule("cabinet", Mode.WALL, 0.5),
        Rule("potted plant", Mode.CORNER, 0.6, (1, 2)),
        Rule("vase", Mode.ON, 0.5, parent="dining table"),
        Rule("clock", Mode.WALLMOUNT, 0.3),
        Rule("tv", Mode.WALLMOUNT, 0.1),
    ),
    K.BEDROOM: (
        Rule("bed", Mode.WALL),
        Rule("nightstand", Mode.BESIDE, 1.0, (1, 2), "bed"),
        Rule("wardrobe", Mode.WALL, 0.8),
        Rule("desk", Mode.WALL, 0.2),
        Rule("chair", Mode.FRONT, 1.0, parent="desk"),
        Rule("chair", Mode.CORNER, 0.3),
        Rule("potted plant", Mode.CORNER, 0.3),
        Rule("tv", Mode.WALLMOUNT, 0.25),
        Rule("book", Mode.ON, 0.4, parent="nightstand"),
        Rule("clock", Mode.WALLMOUNT, 0.3),
    ),
    K.BATHROOM: (
        Rule("toilet", Mode.WALL),
        Rule("sink", Mode.WALL),
        Rule("bathtub", Mode.CORNER, 0.7),
        Rule("potted plant", Mode.CORNER, 0.15),
    ),
    K.OFFICE: (
        Rule("desk", Mode.WALL),
        Rule("chair", Mode.FRONT, 1.0, parent="desk"),
        Rule("laptop", Mode.ON, 0.8, parent="desk"),
        Rule("book", Mode.ON, 0.5, (1, 2), "desk"),
        Rule("bookshelf", Mode.WALL, 0.9, (1, 2)),
        Rule("potted plant", Mode.CORNER, 0.5),
        Rule("couch", Mode.WALL, 0.2),
        Rule("clock", Mode.WALLMOUNT, 0.3),
    ),
    K.HALLWAY: (
        Rule("potted plant", Mode.WALL, 0.6, (1, 2)),
        Rule("bench", Mode.WALL, 0.3),
        Rule("cabinet", Mode.WALL, 0.3),
        Rule("clock", Mode.WALLMOUNT, 0.3),
    ),
}
