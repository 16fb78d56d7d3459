"""The episode's layout map as stored in Redis: written by the mapper, read by the planner.

Stored as a versioned hash at ``keys.episode(episode_id, MAP_PART)`` with one
encoded array field per channel and a JSON ``meta`` field. Channels are bool
arrays of shape ``(size_cells, size_cells)`` in the grid of
:class:`objnav.geometry.MapGeometry`:

- ``obstacle``: something between 25 cm and camera height + 50 cm was seen there
- ``explored``: inside the vision range of some observation
- ``collision``: a forward move failed there (written from ``collided`` flags)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from objnav.encoding import ArraySpec, decode_array, encode_array
from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid

MAP_PART = "map"
CHANNELS: tuple[str, ...] = ("obstacle", "explored", "collision")
META_FIELD = "meta"



@dataclass
class LayoutMap:
    obstacle: BoolGrid
    explored: BoolGrid
    collision: BoolGrid
    geometry: MapGeometry = field(default_factory=MapGeometry)
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def empty(cls, geometry: MapGeometry | None = None) -> LayoutMap:
        geo = geometry or MapGeometry()
        shape = (geo.size_cells, geo.size_cells)
        return cls(np.zeros(shape, bool), np.zeros(shape, bool), np.zeros(shape, bool), geo)

    def to_fields(self, channels: tuple[str, ...] = CHANNELS) -> dict[str, bytes]:
        """The stored form of ``channels`` and the meta (a commit may write only the channels it
        changed)."""
        fields = {name: encode_array(getattr(self, name)) for name in channels}
        meta = {
            **self.meta,
            "size_cells": self.geometry.size_cells,
            "cell_size_m": self.geometry.cell_size_m,
        }
        fields[META_FIELD] = json.dumps(meta).encode()
        return fields

    def copy(self) -> LayoutMap:
        """A map with its own writable channels and meta."""
        return LayoutMap(
            self.obstacle.copy(),
            self.explored.copy(),
            self.collision.copy(),
            self.geometry,
            meta=json.loads(json.dumps(self.meta)),
        )

    @classmethod
    def from_fields(cls, fields: dict[str, bytes]) -> LayoutMap:
        meta: dict[str, Any] = json.loads(fields[META_FIELD])
        geo = MapGeometry(int(meta["size_cells"]), float(meta["cell_size_m"]))
        spec = ArraySpec("bool", (geo.size_cells, geo.size_cells))
        arrays: dict[str, BoolGrid] = {
            name: decode_array(fields[name], spec, name=name, writable=True)  # type: ignore[misc]
            for name in CHANNELS
        }
        return cls(**arrays, geometry=geo, meta=meta)
