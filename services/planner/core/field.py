"""The geodesic distance field: scikit-fmm from the goal region over the traversable cells.

FMM's front moves between 4-neighbours only, so a field reaches exactly the 4-connected
components of the traversable cells that hold a seed (:func:`reached_by`). That is known
from connected-component labels in a few milliseconds, before any FMM run: a goal cut off
from the agent costs no field, and a field is computed only over the box its components
span (:func:`distance_field_over`), with the same values as over the whole grid.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.ma as ma
import numpy.typing as npt
import skfmm

from objnav.grids import BoolGrid, Float32Grid

Labels = npt.NDArray[np.int32]
"""4-connected component of each cell, shape (H, W); 0 where not traversable."""


SLOW_COST = 4.0
"""A cell of ``slow`` (a narrow passage) costs this many cells of travel."""


def distance_field(traversable: BoolGrid, goal: BoolGrid, slow: BoolGrid | None = None) -> Float32Grid:
    """FMM distance (cells) from ``goal`` to every traversable cell; ``inf`` where not reachable.

    Parameters
    ----------
    traversable : ndarray of shape (H, W), bool
    goal : ndarray of shape (H, W), bool
        Goal cells; only the traversable ones seed the front. At least one must be traversable.
    slow : ndarray of shape (H, W), bool, optional
        Cells crossed at 1 / ``SLOW_COST`` speed (the field is then a travel cost, in cells):
        a path takes them only where it must.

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
    if slow is not None and slow.any():
        dist = skfmm.travel_time(phi, np.where(slow, 1.0 / SLOW_COST, 1.0), dx=1.0)
    else:
        dist = skfmm.distance(phi, dx=1.0)
    out: Float32Grid = ma.filled(dist, np.inf).astype(np.float32)
    out[seeds] = 0.0
    return out


def component_labels(traversable: BoolGrid) -> Labels:
    """The 4-connected components of the traversable cells (the neighbours FMM moves between)."""
    _, labels = cv2.connectedComponents(traversable.view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    return np.asarray(labels, np.int32)


def reached_by(labels: Labels, seeds: BoolGrid) -> BoolGrid:
    """The cells a field from ``seeds`` reaches (finite): those of the components holding a seed."""
    holds_seed = np.zeros(int(labels.max()) + 1, bool)
    holds_seed[labels[seeds]] = True
    holds_seed[0] = False  # not traversable
    reach: BoolGrid = holds_seed[labels]
    return reach


def distance_field_over(
    traversable: BoolGrid, seeds: BoolGrid, reach: BoolGrid, slow: BoolGrid | None = None
) -> Float32Grid:
    """:func:`distance_field`, run only over the bounding box of ``reach`` (which must hold
    every component with a seed, e.g. :func:`reached_by`'s answer); ``inf`` outside it."""
    rows = np.flatnonzero(reach.any(axis=1))
    cols = np.flatnonzero(reach.any(axis=0))
    if len(rows) == 0:
        raise ValueError("no traversable goal cell")
    height, width = reach.shape
    r0, r1 = max(int(rows[0]) - 1, 0), min(int(rows[-1]) + 2, height)
    c0, c1 = max(int(cols[0]) - 1, 0), min(int(cols[-1]) + 2, width)
    if (r0, c0, r1, c1) == (0, 0, height, width):
        return distance_field(traversable, seeds, slow)
    box = np.s_[r0:r1, c0:c1]
    out: Float32Grid = np.full(reach.shape, np.inf, np.float32)
    out[box] = distance_field(traversable[box], seeds[box], None if slow is None else slow[box])
    return out
