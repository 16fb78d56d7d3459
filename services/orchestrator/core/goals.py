"""Which detected goal instance the agent goes to.

The mapper turns every goal detection into object cells and groups them into instances, each with
the frames it was seen in. A false detection of the goal is most often a single frame: the agent
walks to it and stops in the wrong place. A real object stays in view for several frames as the
agent moves or turns. So an instance becomes the goal only once it was seen in ``min_frames``
frames (1: at first sight, as in the thesis).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from objnav.contracts.mapper import Cell, ObjectInstance, ObjectsResponse
from objnav.contracts.planner import MAX_GOAL_CELLS

DROPPED_RADIUS_M = 0.75
"""An instance whose centre lies this close to a dropped goal's is not gone to again."""


def confirmed_goal(
    objects: ObjectsResponse,
    category: str,
    min_frames: int,
    dropped_xy_m: Sequence[tuple[float, float]] = (),
) -> ObjectInstance | None:
    """The nearest instance of ``category`` seen in at least ``min_frames`` frames, if any.

    ``dropped_xy_m``: centres of goals dropped this episode (they vanished on approach,
    services/orchestrator/core/stop_check.py); an instance seen again there is not gone to again,
    so a detection that reappears from afar cannot draw the agent back for the rest of the episode.
    """
    for instance in objects.instances.get(category) or []:  # nearest first
        if len(instance.frame_keys) < min_frames:
            continue
        if any(math.dist((instance.x_m, instance.y_m), xy) <= DROPPED_RADIUS_M for xy in dropped_xy_m):
            continue
        return instance
    return None


def goal_cells(instance: ObjectInstance, limit: int = MAX_GOAL_CELLS) -> list[Cell]:
    """The cells to plan to for ``instance``: its outline (its nearest cell when the mapper sent none).

    An outline longer than the planner accepts keeps one cell per k x k block of the map (the
    smallest k that fits) and its nearest cell: every part of the object stays within k cells
    of a goal cell, where the goal region's 0.5 m still covers it.
    """
    outline = list(instance.outline or [])
    if not outline:
        return [instance.nearest_cell]
    k = 1
    kept = outline
    while len(kept) > limit:
        k += 1
        blocks: dict[tuple[int, int], Cell] = {}
        for r, c in outline:
            blocks.setdefault((r // k, c // k), (r, c))
        kept = [instance.nearest_cell, *(c for c in blocks.values() if c != instance.nearest_cell)]
    return kept
