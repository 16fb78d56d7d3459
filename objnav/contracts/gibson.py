"""Gibson houses from SemExp-format top-down semantic maps: scene ids, channels, error codes.

A scene id ``gibson:<House>`` or ``gibson:<House>/<floor>`` names one floor of one house
(floor 0 when omitted). The SemExp map of a floor has 16 channels at 5 cm per cell:
channel 0 the navigable floor, channels 1-15 the object categories of
:data:`SEMEXP_CATEGORIES` (SemExp's ``coco_categories`` order).
"""

from __future__ import annotations

import re
from enum import StrEnum

from objnav.errors import register_codes

GIBSON_PREFIX = "gibson:"
HOUSE_NAME_PATTERN = r"[A-Za-z][A-Za-z0-9_-]{0,63}"
GIBSON_SCENE_PATTERN = rf"gibson:{HOUSE_NAME_PATTERN}(/[0-9]{{1,3}})?"
SEMEXP_CELL_SIZE_M = 0.05
SEMEXP_CATEGORIES: tuple[str, ...] = (
    "chair",
    "couch",
    "potted plant",
    "bed",
    "toilet",
    "tv",
    "dining-table",
    "oven",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "cup",
    "bottle",
)
"""Channels 1-15, as SemExp names them."""
SEMEXP_CHANNELS = 1 + len(SEMEXP_CATEGORIES)
OBJNAV_CATEGORY = {"dining-table": "dining table"}
"""SemExp names that objnav spells differently (the procedural houses' vocabulary)."""
GIBSON_PROTOCOL = "gibson-semexp"
"""The protocol name written into metrics of these scenes."""


class GibsonError(StrEnum):
    GIBSON_FILE_INVALID = "GIBSON_FILE_INVALID"
    """Not a readable bz2 pickle (corrupt, truncated, too large) or not SemExp's layout."""
    GIBSON_FOREIGN_GLOBAL = "GIBSON_FOREIGN_GLOBAL"
    """The pickle names a global other than numpy's array reconstruction."""
    GIBSON_CHANNELS = "GIBSON_CHANNELS"
    """A semantic map with missing or extra channels, or of a bad shape or dtype."""
    GIBSON_EPISODE_INVALID = "GIBSON_EPISODE_INVALID"
    """An episode file that is not Habitat ObjectNav JSON, or an episode that cannot run as given."""


register_codes(
    {
        GibsonError.GIBSON_FILE_INVALID: 422,
        GibsonError.GIBSON_FOREIGN_GLOBAL: 422,
        GibsonError.GIBSON_CHANNELS: 422,
        GibsonError.GIBSON_EPISODE_INVALID: 422,
    }
)


def parse_scene_id(scene_id: str) -> tuple[str, int]:
    """``gibson:<House>[/<floor>]`` -> (house, floor); ValueError for anything else."""
    if not re.fullmatch(GIBSON_SCENE_PATTERN, scene_id):
        raise ValueError(f"expected gibson:<House> or gibson:<House>/<floor>, got {scene_id!r}")
    rest = scene_id[len(GIBSON_PREFIX) :]
    house, _, floor = rest.partition("/")
    return house, int(floor) if floor else 0


def scene_id_of(house: str, floor: int = 0) -> str:
    return f"{GIBSON_PREFIX}{house}" if floor == 0 else f"{GIBSON_PREFIX}{house}/{floor}"
