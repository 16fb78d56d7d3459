"""Preview poses for scenes without rooms (Gibson maps): look at each object from open floor."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from services.sim.core.agent import AgentState
from services.sim.core.navgrid import NavGrid
from services.sim.core.scene import Scene

VIEW_DISTANCE_M = (1.2, 3.0)
VIEW_TILT_RAD = -math.pi / 12


def object_views(scene: Scene, nav: NavGrid) -> list[tuple[str, AgentState]]:
    """Per object: from the navigable cell 1.2-3 m away with the most clearance, look at it."""
    cells = np.argwhere(nav.navigable)
    if len(cells) == 0:
        return []
    clearance = ndimage.distance_transform_edt(nav.navigable)[nav.navigable]
    xy = np.array([nav.frame.xy_of(r, c) for r, c in cells])
    views = []
    for obj in scene.objects:
        centre = np.asarray(obj.box.center_xy)
        dist = np.hypot(*(xy - centre).T)
        ok = np.flatnonzero((dist >= VIEW_DISTANCE_M[0]) & (dist <= VIEW_DISTANCE_M[1]))
        if ok.size == 0:
            continue
        x, y = xy[ok[int(np.argmax(clearance[ok]))]]
        yaw = math.atan2(centre[1] - y, centre[0] - x)
        views.append((obj.category, AgentState(float(x), float(y), yaw, VIEW_TILT_RAD)))
    return views
