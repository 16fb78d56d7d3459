"""In-process cache of distance fields, and the test that says when one may be reused.

A cached field is reused only when reusing it gives the same plan as a fresh FMM
run would (up to FMM's discretisation), so any replica without the entry plans the
same: correctness never depends on the cache.

- Cells that became blocked only lengthen paths; if none lies near the cached path
  from the agent, that path is still feasible and as short as before, so still optimal.
- A cell ``c`` that became traversable can shorten the agent's route only if
  ``|agent - c| + euclid(c, goal) < distance(agent)`` (plus two steps of slack for the
  short-term goal's neighbours); otherwise the field around the agent is unchanged.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from threading import Lock

import cv2
import numpy as np

from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.grid import Cell
from services.planner.core.window import Window


@dataclass
class FieldEntry:
    """A distance field over ``window``, computed on ``traversable`` toward ``goal_key``."""

    goal_key: str
    window: Window
    traversable: BoolGrid
    field: Float32Grid
    goal_distance: Float32Grid
    """Euclidean distance (cells) to the goal region's seeds: the shortcut test's lower bound."""
    map_version: int | None
    geometry: MapGeometry
    collision_count: int
    """``EpisodeState.collisions_marked`` when computed."""
    whole_map_fallback: bool = False
    substitute_cell: tuple[int, int] | None = None
    """Window cell the field was computed from instead of the goal (see ``Target``), or None."""


class FieldCache:
    """A thread-safe LRU of one :class:`FieldEntry` per episode (or other caller key)."""

    def __init__(self, max_entries: int = 32) -> None:
        self.max_entries = max_entries
        self._entries: OrderedDict[str, FieldEntry] = OrderedDict()
        self._lock = Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> FieldEntry | None:
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
            return entry

    def put(self, key: str, entry: FieldEntry) -> None:
        if self.max_entries <= 0:
            return
        with self._lock:
            self._entries[key] = entry
            self._entries.move_to_end(key)
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def drop(self, key: str) -> None:
        with self._lock:
            self._entries.pop(key, None)

    def __len__(self) -> int:
        return len(self._entries)


def field_still_valid(
    entry: FieldEntry, traversable: BoolGrid, path: list[Cell], step_cells: int
) -> bool:
    """Whether ``entry.field`` still gives the plan that a fresh FMM run on ``traversable`` would.

    ``traversable`` and ``path`` (waypoints along the cached field, window cells) are in
    ``entry.window``.
    """
    changed = traversable != entry.traversable
    if not changed.any():
        return True
    blocked = changed & entry.traversable
    if blocked.any():
        band = np.zeros(traversable.shape, np.uint8)
        points = np.array([(c, r) for r, c in path], np.int32).reshape(-1, 1, 2)
        # Band half-width: a short-term goal looks `step_cells` around each waypoint.
        thickness = 2 * step_cells + 3
        cv2.polylines(band, [points], isClosed=False, color=1, thickness=thickness)
        for col, row in points[:, 0]:
            cv2.circle(band, (int(col), int(row)), step_cells + 1, 1, thickness=-1)
        if (blocked & band.view(bool)).any():
            return False
    freed = changed & traversable
    if freed.any():
        start = path[0]
        rows, cols = np.nonzero(freed)
        via = np.hypot(rows - start[0], cols - start[1]) + entry.goal_distance[rows, cols]
        if float(via.min()) < float(entry.field[start]) + 2 * step_cells:
            return False
    return True
