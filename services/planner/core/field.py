"""The geodesic distance field: scikit-fmm from the goal region over the traversable cells."""

from __future__ import annotations

import numpy as np
import numpy.ma as ma
import skfmm

from objnav.grids import BoolGrid, Float32Grid


def distance_field(traversable: BoolGrid, goal: BoolGrid) -> Float32Grid:
    """FMM distance (cells) from ``goal`` to every traversable cell; ``inf`` where not reachable.

    Parameters
    ----------
    traversable : ndarray of shape (H, W), bool
    goal : ndarray of shape (H, W), bool
        Goal cells; only the traversable ones seed the front. At least one must be traversable.

    Returns
    -------
    ndarray of shape (H, W), float32, cells. Goal cells are 0, blocked and unreachable cells inf.
    """
    seeds = goal & traversable
    if not seeds.any():
        raise ValueError("no traversable goal cell")
    phi = ma.masked_array(np.ones(traversable.shape), mask=~traversable)
    phi[seeds] = 0.0
    if seeds.all() or traversable.sum() == seeds.sum():
        return np.where(seeds, 0.0, np.inf).astype(np.float32)
    dist = skfmm.distance(phi, dx=1.0)
    out: Float32Grid = ma.filled(dist, np.inf).astype(np.float32)
    out[seeds] = 0.0
    return out
