"""Map a model's class names onto objnav's category vocabulary.

objnav names categories with COCO's words (``chair``, ``couch``, ``potted plant``,
``bed``, ``toilet``, ``tv``, ``dining table``, ...). Weights trained elsewhere
spell them differently (Pascal VOC's ``sofa``, ``tvmonitor``, ``pottedplant``;
Open Images' ``houseplant``; snake_case exports), so every class name is first
normalised (lower case, ``_`` and ``-`` become spaces, runs of spaces collapse)
and then looked up in an alias table. Names that are not aliases pass through
normalised, so context categories (``sink``, ``refrigerator``) keep their name.
An alias that maps to the empty string drops the class.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

DEFAULT_ALIASES: Mapping[str, str] = {
    "sofa": "couch",
    "settee": "couch",
    "tvmonitor": "tv",
    "tv monitor": "tv",
    "television": "tv",
    "tv set": "tv",
    "pottedplant": "potted plant",
    "plant": "potted plant",
    "houseplant": "potted plant",
    "flowerpot": "potted plant",
    "diningtable": "dining table",
    "table": "dining table",
    "armchair": "chair",
    "toilet bowl": "toilet",
    "fridge": "refrigerator",
    "cellphone": "cell phone",
}
"""Built-in aliases (normalised spelling -> objnav category); settings add to or override them."""

_SPACES = re.compile(r"\s+")


def normalise(name: str) -> str:
    """``"Potted_Plant "`` -> ``"potted plant"``."""
    return _SPACES.sub(" ", name.replace("_", " ").replace("-", " ")).strip().lower()


def build_aliases(overrides: Mapping[str, str] | None = None) -> dict[str, str]:
    """The built-in table with ``overrides`` applied (keys normalised; ``""`` drops a class)."""
    table = {normalise(k): v for k, v in DEFAULT_ALIASES.items()}
    for name, category in (overrides or {}).items():
        table[normalise(name)] = normalise(category) if category else ""
    return table


def to_category(name: str, aliases: Mapping[str, str]) -> str | None:
    """objnav's category for one class name, or ``None`` when the class is dropped."""
    key = normalise(name)
    category = aliases.get(key, key)
    return category or None


def map_class_names(names: Mapping[int, str], aliases: Mapping[str, str]) -> dict[int, str | None]:
    """Class index -> objnav category (``None``: dropped) for a model's ``names`` table."""
    return {int(index): to_category(name, aliases) for index, name in names.items()}
