"""Solid furniture that would bury a goal instance is cut back to the part beside it (pure).

SemExp's footprints overlap: a bathroom's toilet inside an "oven" footprint (Pomaria), a plant in
a sink's (Lindenwood, Coffeen). A solid block built on the outer footprint hides the goal from
every pose, so the visibility audit found these instances never visible. A solid box that covers
part of a goal instance keeps the largest of the four slabs of it that lie wholly beside the goal's
footprint (each side at least the category's minimum), or is left out when none is big enough.
Furniture with legs (a dining table) hides nothing and is left as it is.
"""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Polygon

from services.sim.core.scene import OrientedBox

SOLID_CATEGORIES = frozenset({"oven", "refrigerator", "sink"})
BURIED_SHARE = 0.2
"""A goal footprint overlapped by more than this share of its area counts as buried."""


def _polygon(box: OrientedBox) -> Polygon:
    return Polygon(box.corners_xy())


def _local(box: OrientedBox, xy: np.ndarray) -> np.ndarray:
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    d = xy - np.asarray(box.center_xy)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def _slab(box: OrientedBox, axis: int, lo: float, hi: float) -> OrientedBox:
    """The part of ``box`` between ``lo`` and ``hi`` along its local ``axis`` (0: width, 1: depth)."""
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    mid = (lo + hi) / 2
    dx, dy = (mid, 0.0) if axis == 0 else (0.0, mid)
    center = (box.center_xy[0] + c * dx - s * dy, box.center_xy[1] + s * dx + c * dy)
    w, d, h = box.size_m
    size = (hi - lo, d, h) if axis == 0 else (w, hi - lo, h)
    return OrientedBox(center, box.yaw_rad, size, box.base_z_m)


def trim_around(box: OrientedBox, goals: list[OrientedBox], min_side_m: float) -> OrientedBox | None:
    """``box`` cut back so that it buries none of ``goals`` (None: nothing big enough is left)."""
    for goal in goals:
        goal_poly = _polygon(goal)
        if goal_poly.area <= 0 or _polygon(box).intersection(goal_poly).area <= BURIED_SHARE * goal_poly.area:
            continue
        corners = _local(box, goal.corners_xy())
        half = (box.size_m[0] / 2, box.size_m[1] / 2)
        slabs = []
        for axis in (0, 1):
            g_lo, g_hi = float(corners[:, axis].min()), float(corners[:, axis].max())
            for lo, hi in ((-half[axis], min(g_lo, half[axis])), (max(g_hi, -half[axis]), half[axis])):
                if hi - lo >= min_side_m:
                    slabs.append(_slab(box, axis, lo, hi))
        if not slabs:
            return None
        box = max(slabs, key=lambda b: b.size_m[0] * b.size_m[1])
    return box
