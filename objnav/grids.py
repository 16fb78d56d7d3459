"""Type aliases of the 2-D grids every service passes around, indexed (row, col).

One place for them, so a mask is the same type in the mapper, the planner and the simulator,
and a float grid says its precision in its name."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

BoolGrid = npt.NDArray[np.bool_]
"""(H, W) mask: occupied, explored, navigable, ... cells."""
Float32Grid = npt.NDArray[np.float32]
"""(H, W) float32 field, e.g. the planner's distances in cells."""
Float64Grid = npt.NDArray[np.float64]
"""(H, W) float64 field, e.g. the simulator's geodesic distances in metres."""
