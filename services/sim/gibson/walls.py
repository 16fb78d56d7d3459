"""Where a Gibson house's walls stand, from its navigable channel and object footprints (pure).

SemExp's maps hold no walls: the navigable floor (Habitat's navmesh, eroded by the agent's radius,
so the real walls stand a little outside it) and the footprints of labelled objects. Walls go on
the cells that are neither, by these rules (chosen with the visibility audit, ``objnav sim audit``):

1. **The floor, closed over its speckle.** The navigable channel is speckled: single cells and
   1-cell notches inside the floor that no wall explains. They are closed (a 3 x 3 closing, then
   pockets of at most :data:`SPECKLE_MAX_CELLS` cells enclosed by the floor are filled) before any
   distance to the floor is measured; the protocol's own grids keep the channel as it is.
2. **A band round the floor and the objects**: cells set back more than :data:`WALL_SETBACK_M` from
   the closed floor and within :data:`WALL_BAND_M` of it or of an object, so the house is closed
   (every view ends on a wall, the floor or the ceiling).
3. **Thin partitions** (only with ``OBJNAV_SIM_GIBSON_CLOSE_PARTITIONS=true``): a gap of non-floor
   cells narrower than the two setbacks (at most ``2 * setback + 1`` cells, floor on both sides along
   a row, a column or a diagonal) gets a wall along its middle, so two rooms a few cells apart never
   see into each other. Off by default: with it, the visibility audit's leak frames fell from 0.345
   to 0.250 of all frames, but nearest-frontier's explored share at step 250 fell on each of the 5
   houses measured (Cosmos 0.76 -> 0.27, Benevolence 0.98 -> 0.76): such gaps are most of the
   interior walls of these maps, and with them closed the agent must find doorways its own map
   narrows (benchmarks/README.md, issue 17).
4. **Open round objects**: the ring the agent's radius leaves between the floor and an object stays
   open (:data:`OBJECT_CLEARANCE_M`, :data:`OBJECT_RING_M`), and an object 0.25-1.0 m from where the
   agent can stand keeps a wall-free lens towards it (:func:`sight_lenses`); neither opens a
   partition. The lens is measured from the floor dilated by the protocol's 2 cells (where the agent
   stands), not from the bare channel: measured from the channel, objects 1.0-1.1 m from it had
   stand cells within 1 m, so a success region, but a wall between (Hiteman's toilet was never
   visible from its success region; the audit, 4 of 379 instances).
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from objnav.grids import BoolGrid, Float64Grid

G = TypeVar("G", bound=np.generic)

WALL_SETBACK_M = 0.10
"""Default of ``OBJNAV_SIM_GIBSON_WALL_SETBACK_M``. SemExp's interior walls are 20-30 cm gaps in the
channel (a thin wall plus about 0.1 m of navmesh erosion each side), so 0.10 m puts walls where they
stood; 0.18 m (the agent's radius) widens corridors and doorways by 16 cm but leaves gaps under 0.36 m
without a wall (benchmarks/README.md, issue 17: coverage up, leak frames up)."""
WALL_BAND_M = 0.5
OBJECT_CLEARANCE_M = 0.25
OBJECT_RING_M = 0.25
SIGHT_MAX_GAP_M = 1.0
"""Instances farther than this from the floor get no sight lens (the success radius is 1 m)."""
SIGHT_MARGIN_M = 0.10
STAND_DILATION_CELLS = 2
"""The protocol's grid is the navigable channel dilated by this many cells (``protocol.py``)."""
SPECKLE_MAX_CELLS = 16
"""Pockets of at most this many non-floor cells (0.04 m2) enclosed by the floor are speckle."""
_DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))


def closed_floor(navigable: BoolGrid, objects_any: BoolGrid) -> BoolGrid:
    """The navigable channel closed over its speckle (never over an object's footprint)."""
    closed = ndimage.binary_closing(navigable, structure=np.ones((3, 3)), border_value=0) | navigable
    closed &= ~objects_any
    pockets, count = ndimage.label(~closed & ~objects_any)
    if count:
        sizes = np.bincount(pockets.ravel(), minlength=count + 1)
        border = np.unique(np.concatenate([pockets[0], pockets[-1], pockets[:, 0], pockets[:, -1]]))
        small = sizes <= SPECKLE_MAX_CELLS
        small[0] = False
        small[border] = False
        closed |= small[pockets]
    return np.asarray(closed)


def _shift(grid: npt.NDArray[G], d_row: int, d_col: int, fill: object) -> npt.NDArray[G]:
    """``out[r, c] = grid[r + d_row, c + d_col]`` (``fill`` outside)."""
    out = np.full_like(grid, fill)
    h, w = grid.shape
    rs, rd = (slice(d_row, h), slice(0, h - d_row)) if d_row >= 0 else (slice(0, h + d_row), slice(-d_row, h))
    cs, cd = (slice(d_col, w), slice(0, w - d_col)) if d_col >= 0 else (slice(0, w + d_col), slice(-d_col, w))
    out[rd, cd] = grid[rs, cs]
    return out


def thin_partitions(
    floor: BoolGrid, objects_any: BoolGrid, dist_floor_m: Float64Grid, reach_cells: int
) -> BoolGrid:
    """Middle cells of every non-floor, non-object gap with floor on both sides within
    ``reach_cells`` along a row, column or diagonal (a partition too thin for the band)."""
    gap = ~floor & ~objects_any
    out = np.zeros(floor.shape, bool)
    for d_row, d_col in _DIRECTIONS:
        before = np.zeros(floor.shape, bool)
        after = np.zeros(floor.shape, bool)
        for k in range(1, reach_cells + 1):
            before |= _shift(floor, -k * d_row, -k * d_col, False)
            after |= _shift(floor, k * d_row, k * d_col, False)
        ridge = (dist_floor_m >= _shift(dist_floor_m, -d_row, -d_col, 0.0)) & (
            dist_floor_m >= _shift(dist_floor_m, d_row, d_col, 0.0)
        )
        out |= gap & before & after & ridge
    # 4-connected, so no line of sight slips between two diagonal cells
    grown = ndimage.binary_dilation(out, structure=ndimage.generate_binary_structure(2, 1))
    return np.asarray(out | (grown & gap & (dist_floor_m > 0)))


def sight_lenses(
    objects: BoolGrid, dist_floor_m: Float64Grid, dist_stand_m: Float64Grid, cell_size_m: float
) -> BoolGrid:
    """Cells to keep free of walls so every instance can be seen from where the agent stands: for an
    instance farther than :data:`OBJECT_RING_M` from the floor whose footprint lies ``gap`` (at most
    :data:`SIGHT_MAX_GAP_M`) from the stand cells, the cells within ``gap`` + :data:`SIGHT_MARGIN_M`
    of both the instance and the stand cells. The wall behind the instance (farther away) stays."""
    out = np.zeros(dist_floor_m.shape, bool)
    reach = math.ceil((SIGHT_MAX_GAP_M + SIGHT_MARGIN_M) / cell_size_m) + 1
    for channel in objects:
        labels, count = ndimage.label(channel, structure=np.ones((3, 3)))
        for box, index in zip(ndimage.find_objects(labels), range(1, count + 1), strict=True):
            r0, c0 = max(box[0].start - reach, 0), max(box[1].start - reach, 0)
            r1, c1 = box[0].stop + reach, box[1].stop + reach
            mask = labels[r0:r1, c0:c1] == index
            near = dist_stand_m[r0:r1, c0:c1]
            gap = float(near[mask].min())
            if float(dist_floor_m[r0:r1, c0:c1][mask].min()) <= OBJECT_RING_M or gap > SIGHT_MAX_GAP_M:
                continue
            limit = gap + SIGHT_MARGIN_M
            to_instance = ndimage.distance_transform_edt(~mask) * cell_size_m
            out[r0:r1, c0:c1] |= (to_instance <= limit) & (near <= limit)
    return out


def wall_cells(
    navigable: BoolGrid,
    objects: BoolGrid,
    cell_size_m: float,
    close_partitions: bool = False,
    setback_m: float = WALL_SETBACK_M,
) -> tuple[BoolGrid, BoolGrid]:
    """(H, W) wall cells of a house from its (H, W) navigable channel and (C, H, W) footprints: the
    band (rules 1, 2, 4) and the thin partitions (rule 3), apart: the agent never enters either, but
    only the band keeps it a near plane away (a partition is thinner than the camera's near plane
    and the agent's radius together, and the cells beside it stay where the agent may stand, so
    every start on the navigable channel stays valid)."""
    any_obj = np.asarray(objects.any(axis=0), bool)
    floor = closed_floor(navigable, any_obj)
    dist_floor = ndimage.distance_transform_edt(~floor) * cell_size_m
    if any_obj.any():
        dist_obj = ndimage.distance_transform_edt(~any_obj) * cell_size_m
    else:
        dist_obj = np.full(navigable.shape, np.inf)
    free = ~floor & ~any_obj
    band = free & (dist_floor > setback_m) & (np.minimum(dist_floor, dist_obj) <= WALL_BAND_M)
    ring = (dist_obj <= OBJECT_CLEARANCE_M) & (dist_floor <= OBJECT_RING_M)
    # the agent stands on the floor dilated by the protocol's 2 cells: lenses are measured from there
    reach_m = STAND_DILATION_CELLS * cell_size_m
    dist_stand = np.maximum(dist_floor - reach_m, 0.0)
    band &= ~ring & ~sight_lenses(objects, dist_floor, dist_stand, cell_size_m)
    reach = round(setback_m / cell_size_m) + 1
    if not close_partitions:
        return np.asarray(band), np.zeros(band.shape, bool)
    partitions = thin_partitions(floor, any_obj, dist_floor, reach) & ~band
    return np.asarray(band), partitions
