"""Geodesic distances on the navigable grid (scikit-fmm) and Habitat's view points."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt
import skfmm
from scipy import ndimage

from objnav.grids import Float64Grid
from services.sim.core.navgrid import GridFrame, NavGrid
from services.sim.core.scene import SceneObject

VIEW_POINT_RADIUS_M = 1.0


def footprint_mask(frame: GridFrame, obj: SceneObject) -> npt.NDArray[np.bool_]:
    canvas = np.zeros(frame.shape, np.uint8)
    px = frame.pixels_of(obj.box.corners_xy()) - 0.5
    cv2.fillPoly(canvas, [np.round(px * 16).astype(np.int32)], 1, shift=4)
    if not canvas.any():  # smaller than a cell: mark the cell of its centre
        row, col = frame.cell_of(*obj.box.center_xy)
        if frame.contains(row, col):
            canvas[row, col] = 1
    return canvas.astype(bool)


def sight_passable(nav: NavGrid, see_over: Sequence[SceneObject] = ()) -> npt.NDArray[np.bool_]:
    """The cells a view point's distance is measured through: free floor and the ``see_over`` objects."""
    passable = nav.free.copy()
    for low in see_over:
        passable |= footprint_mask(nav.frame, low)
    return passable


def view_points(
    nav: NavGrid,
    objects: list[SceneObject],
    radius_m: float = VIEW_POINT_RADIUS_M,
    see_over: Sequence[SceneObject] = (),
) -> npt.NDArray[np.bool_]:
    """Navigable cells within ``radius_m`` of any of the objects' footprints, from which they are in sight.

    The distance is measured through free floor and over the ``see_over`` objects (furniture
    lower than the camera: a coffee table in front of a couch hides nothing), not through walls
    or tall furniture: a spot behind the wall of the object's room is no view point of it,
    although it may lie within a metre. Habitat's view points are likewise the navigable points
    near the object from which it is visible."""
    passable = sight_passable(nav, see_over)
    near = np.zeros(nav.frame.shape, bool)
    for obj in objects:
        footprint = footprint_mask(nav.frame, obj)
        # Only cells within radius_m of the footprint can be view points, and the fast marching
        # reaches each of them from nearer cells only: marching in a window around the footprint
        # gives them exactly the values of the whole grid, at a fraction of its cost.
        window = _window_around(footprint, radius_m / nav.frame.cell_size_m + WINDOW_MARGIN_CELLS)
        dist_m = geodesic_field((passable | footprint)[window], footprint[window], nav.frame.cell_size_m)
        near[window] |= dist_m <= radius_m
    return near & nav.navigable


WINDOW_MARGIN_CELLS = 2
"""Cells beyond the view-point radius kept around a footprint (the window's edge is a wall)."""


def _window_around(mask: npt.NDArray[np.bool_], radius_cells: float) -> tuple[slice, slice]:
    """The rows and columns of ``mask``'s bounding box grown by ``radius_cells``, within the grid."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return slice(0, 0), slice(0, 0)
    grow = math.ceil(radius_cells)
    height, width = mask.shape
    return (
        slice(max(int(rows.min()) - grow, 0), min(int(rows.max()) + grow + 1, height)),
        slice(max(int(cols.min()) - grow, 0), min(int(cols.max()) + grow + 1, width)),
    )


def goal_field(
    nav: NavGrid, instances: list[SceneObject], see_over: Sequence[SceneObject] = ()
) -> tuple[npt.NDArray[np.bool_], Float64Grid]:
    """The goal's view points and the geodesic distance (m) from every navigable cell to them."""
    points = view_points(nav, instances, see_over=see_over)
    return points, geodesic_field(nav.navigable, points, nav.frame.cell_size_m)


def below_sight(objects: Sequence[SceneObject], sensor_height_m: float) -> list[SceneObject]:
    """The objects whose top is below the camera: what an agent sees over."""
    return [o for o in objects if o.box.top_z_m < sensor_height_m]


def geodesic_field(
    navigable: npt.NDArray[np.bool_], targets: npt.NDArray[np.bool_], cell_size_m: float
) -> Float64Grid:
    """Geodesic distance (metres) from every navigable cell to the nearest target cell.

    Parameters
    ----------
    navigable : ndarray of shape (H, W), bool
    targets : ndarray of shape (H, W), bool; only navigable targets count
    cell_size_m : float

    Returns
    -------
    ndarray of shape (H, W), float64: 0 on targets, ``inf`` where unreachable.
    """
    targets = targets & navigable
    out = np.full(navigable.shape, np.inf)
    if not targets.any():
        return out
    phi = np.ma.MaskedArray(np.where(targets, 0.0, 1.0), mask=~navigable)
    dist = skfmm.distance(phi, dx=cell_size_m)
    reached = ~np.ma.getmaskarray(dist)
    out[reached] = np.asarray(dist)[reached]
    # scikit-fmm also fills navigable islands that never touch a target: keep them unreachable
    labels, _ = ndimage.label(navigable)
    seeds = np.unique(labels[targets])
    out[~np.isin(labels, seeds)] = np.inf
    return out


def distance_at(field: Float64Grid, frame: GridFrame, x_m: float, y_m: float) -> float:
    """Geodesic distance at a continuous position: 0 inside a target cell, else the best
    neighbour's value plus the straight step to that neighbour's centre."""
    row, col = frame.cell_of(x_m, y_m)
    if frame.contains(row, col) and field[row, col] == 0.0:
        return 0.0
    best = math.inf
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = row + dr, col + dc
            if frame.contains(r, c) and math.isfinite(field[r, c]):
                cx, cy = frame.xy_of(r, c)
                best = min(best, float(field[r, c]) + math.hypot(x_m - cx, y_m - cy))
    return best
