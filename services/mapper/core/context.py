"""The contextual frontier representation: which observations describe which frontier.

Each observation keeps its field of view in a compact form: the agent's position
and heading, the HFOV, and for ``fov_rays`` bearings across the HFOV the distance
to the first obstacle cell on the map right after the observation was integrated
(capped at ``fov_max_range_m``). At query time the thesis's triangle (vertex at
the agent, angle = HFOV, range = 1.2 x the farthest frontier cell) is the set of
cells inside the triangle and in front of the first obstacle along their bearing.

A frame describes a frontier when its triangle covers more than 50% of the
frontier's cells inside a window of ``local_w / 6`` around the frontier's
centroid; at most 8 such frames are kept, sampled evenly in time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid
from services.mapper.core.config import MapperConfig
from services.mapper.core.frontiers import FrontierChain

RAY_STEP_CELLS = 0.75
"""Ray sampling step: below one cell, so a gap-closed (4-connected) wall is never stepped over."""
_MAX_RAY_OFFSET = 6
"""Rays looked at on each side of a cell's centre ray (3 degrees at 0.5 degree spacing)."""
_TOLERANCE_CELLS = 2.0
"""Angular tolerance of the shadow test, in cells at the cell's distance: one for the cell's own
extent and one for the blocking cell's (a wall end lies anywhere inside its cell)."""
FloatArray = npt.NDArray[np.float32]


@dataclass(frozen=True)
class View:
    """One observation's field of view (episode frame)."""

    x_m: float
    y_m: float
    heading_rad: float
    hfov_rad: float
    rays_m: FloatArray
    """Shape (R,): free distance along bearings ``linspace(-hfov/2, +hfov/2, R)`` (ccw > 0)."""


def cells_xy_m(
    geo: MapGeometry, rows: npt.NDArray[np.integer], cols: npt.NDArray[np.integer]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Episode-frame centres of many cells (the array form of ``MapGeometry.xy_of``)."""
    row0, col0 = geo.origin_cell
    x_m = (np.asarray(cols, np.float64) - col0) * geo.cell_size_m
    y_m = (row0 - np.asarray(rows, np.float64)) * geo.cell_size_m
    return x_m, y_m


def ray_bearings_rad(hfov_rad: float, n_rays: int) -> npt.NDArray[np.float64]:
    return np.linspace(-hfov_rad / 2.0, hfov_rad / 2.0, n_rays)


def close_diagonal_gaps(obstacle: BoolGrid) -> BoolGrid:
    """``obstacle`` plus every cell whose two 4-neighbours on a common corner are obstacles.

    Only the diagonal steps of a line get filled: straight walls keep their thickness
    and wall ends (door jambs) do not grow, so shadows stay where the depth put them.
    """
    padded = np.pad(obstacle, 1)
    north, south = padded[:-2, 1:-1], padded[2:, 1:-1]
    west, east = padded[1:-1, :-2], padded[1:-1, 2:]
    solid: BoolGrid = obstacle | (north & east) | (east & south) | (south & west) | (west & north)
    return solid


def cast_rays(
    obstacle: BoolGrid,
    geo: MapGeometry,
    x_m: float,
    y_m: float,
    heading_rad: float,
    hfov_rad: float,
    config: MapperConfig,
) -> FloatArray:
    """Distance along each bearing to the first obstacle cell (or the map's edge).

    Diagonal gaps are closed first: a wall seen at a grazing angle is an 8-connected
    line of cells whose diagonal steps a ray would slip through. Samples
    every ``RAY_STEP_CELLS``; obstacle cells within the agent's radius are ignored (the body
    stands there, so they are noise).
    """
    reach = math.ceil(config.fov_max_range_m / geo.cell_size_m) + 2
    row0, col0 = geo.cell_of(x_m, y_m)
    top, left = max(row0 - reach, 0), max(col0 - reach, 0)
    solid = close_diagonal_gaps(obstacle[top : row0 + reach + 1, left : col0 + reach + 1])
    step_m = geo.cell_size_m * RAY_STEP_CELLS
    t_m = np.arange(config.agent_radius_m, config.fov_max_range_m + step_m, step_m)
    angles = heading_rad + ray_bearings_rad(hfov_rad, config.fov_rays)
    xs = x_m + np.cos(angles)[:, None] * t_m[None, :]
    ys = y_m + np.sin(angles)[:, None] * t_m[None, :]
    rows, cols = geo.cells_of(xs, ys)
    rows, cols = rows - top, cols - left
    inside = (rows >= 0) & (rows < solid.shape[0]) & (cols >= 0) & (cols < solid.shape[1])
    hit = ~inside
    hit[inside] = solid[rows[inside], cols[inside]]
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), len(t_m))
    t_ext = np.append(t_m, config.fov_max_range_m)
    rays_m: FloatArray = np.minimum(t_ext[first], config.fov_max_range_m).astype(np.float32)
    return rays_m


def coverage(
    views: Sequence[View],
    rows: npt.NDArray[np.integer],
    cols: npt.NDArray[np.integer],
    range_m: npt.NDArray[np.floating],
    geo: MapGeometry,
) -> npt.NDArray[np.bool_]:
    """Which cells each view's masked triangle covers.

    Parameters
    ----------
    views : N views (all with the same number of rays)
    rows, cols : M cells
    range_m : shape (N,), each triangle's range (its height along the heading)

    Returns
    -------
    ndarray of shape (N, M), bool
    """
    if not views or len(rows) == 0:
        return np.zeros((len(views), len(rows)), bool)
    vx = np.array([v.x_m for v in views])[:, None]
    vy = np.array([v.y_m for v in views])[:, None]
    heading = np.array([v.heading_rad for v in views])[:, None]
    half = np.array([v.hfov_rad / 2.0 for v in views])[:, None]
    rays = np.stack([v.rays_m for v in views])
    cx, cy = cells_xy_m(geo, rows, cols)
    dx, dy = cx[None, :] - vx, cy[None, :] - vy
    dist = np.hypot(dx, dy)
    bearing = np.remainder(np.arctan2(dy, dx) - heading + math.pi, 2.0 * math.pi) - math.pi
    candidate = (np.abs(bearing) <= half) & (dist * np.cos(bearing) <= np.asarray(range_m, float)[:, None])
    covered: npt.NDArray[np.bool_] = dist < geo.cell_size_m / 2.0  # the vertex
    view_i, cell_i = np.nonzero(candidate)  # sparse: most views face away from most cells
    if len(view_i):
        free_m = _free_range(
            rays, view_i, bearing[view_i, cell_i], half[view_i, 0], dist[view_i, cell_i], geo.cell_size_m
        )
        covered[view_i, cell_i] |= dist[view_i, cell_i] <= free_m + geo.cell_size_m / 2.0
    return covered


def _free_range(
    rays: npt.NDArray[np.float32],
    view_i: npt.NDArray[np.intp],
    bearing: npt.NDArray[np.float64],
    half: npt.NDArray[np.float64],
    dist: npt.NDArray[np.float64],
    cell_m: float,
) -> npt.NDArray[np.float64]:
    """Farthest free distance over the rays that pass through a cell (not only its centre's ray).

    One entry per (view, cell) pair: ``rays`` (N, R) holds every view's rays, ``view_i``
    (K,) the pair's view, the other arguments shape (K,).

    Frontier cells lie on shadow lines by construction: the explored area ends where a
    wall's end hides the floor. A cell counts as seen when any ray crossing it (within
    ``_TOLERANCE_CELLS`` of its centre) reaches it, so a grazing ray stopped by the
    jamb's cell does not hide the frontier the depth image saw.
    """
    n_rays = rays.shape[1]
    spacing = 2.0 * half / max(n_rays - 1, 1)
    position = (bearing + half) / spacing
    centre = np.rint(position).astype(int)
    reach = np.arctan2(_TOLERANCE_CELLS * cell_m, np.maximum(dist, cell_m)) / spacing
    best = np.zeros(len(view_i))
    for offset in range(-_MAX_RAY_OFFSET, _MAX_RAY_OFFSET + 1):
        index = centre + offset
        usable = (np.abs(index - position) <= reach + 0.5) & (index >= 0) & (index < n_rays)
        ranges = rays[view_i, np.clip(index, 0, n_rays - 1)]
        best = np.where(usable, np.maximum(best, ranges), best)
    return best


def fov_mask(view: View, range_m: float, geo: MapGeometry) -> tuple[BoolGrid, int, int]:
    """The view's masked triangle rasterised: mask over its bounding box, with the box's top-left."""
    r_cells = math.ceil(range_m / math.cos(view.hfov_rad / 2.0) / geo.cell_size_m) + 1
    row0, col0 = geo.cell_of(view.x_m, view.y_m)
    top, left = max(row0 - r_cells, 0), max(col0 - r_cells, 0)
    bottom = min(row0 + r_cells + 1, geo.size_cells)
    right = min(col0 + r_cells + 1, geo.size_cells)
    rr, cc = np.mgrid[top:bottom, left:right]
    covered = coverage([view], rr.ravel(), cc.ravel(), np.array([range_m]), geo)[0]
    return covered.reshape(rr.shape), top, left


def triangle_ranges_m(
    views: Sequence[View], frontiers: Sequence[FrontierChain], geo: MapGeometry, factor: float
) -> npt.NDArray[np.float64]:
    """Per view: ``factor`` x the distance to the farthest cell of any frontier."""
    if not frontiers:
        return np.zeros(len(views))
    rows = np.concatenate([f.rows for f in frontiers])
    cols = np.concatenate([f.cols for f in frontiers])
    fx, fy = cells_xy_m(geo, rows, cols)
    vx = np.array([v.x_m for v in views])[:, None]
    vy = np.array([v.y_m for v in views])[:, None]
    farthest: npt.NDArray[np.float64] = np.hypot(
        np.asarray(fx)[None, :] - vx, np.asarray(fy)[None, :] - vy
    ).max(axis=1)
    return factor * farthest


def sample_evenly(indices: Sequence[int], at_most: int) -> list[int]:
    """At most ``at_most`` of ``indices`` (kept in order), spread evenly from first to last."""
    if len(indices) <= at_most:
        return list(indices)
    picks = np.unique(np.rint(np.linspace(0, len(indices) - 1, at_most)).astype(int))
    return [indices[i] for i in picks]


def associate(
    frontiers: Sequence[FrontierChain], views: Sequence[View], config: MapperConfig
) -> list[list[int]]:
    """For each frontier, the indices (into ``views``, oldest first) of the frames that describe it."""
    geo = config.geometry
    if not views:
        return [[] for _ in frontiers]
    ranges = triangle_ranges_m(views, frontiers, geo, config.fov_range_factor)
    half_window = config.context_half_window_cells
    out: list[list[int]] = []
    for frontier in frontiers:
        near = (np.abs(frontier.rows - frontier.centroid[0]) <= half_window) & (
            np.abs(frontier.cols - frontier.centroid[1]) <= half_window
        )
        rows, cols = frontier.rows[near], frontier.cols[near]
        fraction = (
            coverage(views, rows, cols, ranges, geo).mean(axis=1) if len(rows) else np.zeros(len(views))
        )
        attached = np.flatnonzero(fraction > config.context_coverage).tolist()
        out.append(sample_evenly(attached, config.context_max_frames))
    return out


VALUE_MAX_VIEWS = 16
VALUE_MIN_WEIGHT = 0.02
VALUE_EDGE_CONFIDENCE = 0.25
"""Confidence at the edge of the field of view (1 on its centre line). VLFM's cos^2 falls to 0
there, but a frontier often *is* a view's edge (where the explored triangle ends sideways)."""


def view_weights(
    frontiers: Sequence[FrontierChain], views: Sequence[View], config: MapperConfig
) -> list[list[tuple[int, float]]]:
    """For each frontier, (view index, weight) of every view that sees its cells, heaviest first.

    The weight is the mean over the chain's cells (within the association window) of
    covered x confidence, the confidence rising from ``VALUE_EDGE_CONFIDENCE`` at the view's
    edges to 1 on its centre line as cos^2(pi/2 x bearing / half-HFOV) (after VLFM).
    Triangles reach the vision range, the farthest any detected object lies, so a frame's
    objects are read only where its depth reached. At most ``VALUE_MAX_VIEWS`` views with
    weight >= ``VALUE_MIN_WEIGHT``.
    """
    geo = config.geometry
    if not views:
        return [[] for _ in frontiers]
    ranges = np.full(len(views), config.vision_range_m + geo.cell_size_m)
    vx = np.array([v.x_m for v in views])[:, None]
    vy = np.array([v.y_m for v in views])[:, None]
    heading = np.array([v.heading_rad for v in views])[:, None]
    half = np.array([v.hfov_rad / 2.0 for v in views])[:, None]
    half_window = config.context_half_window_cells
    out: list[list[tuple[int, float]]] = []
    for frontier in frontiers:
        near = (np.abs(frontier.rows - frontier.centroid[0]) <= half_window) & (
            np.abs(frontier.cols - frontier.centroid[1]) <= half_window
        )
        rows, cols = frontier.rows[near], frontier.cols[near]
        if not len(rows):
            out.append([])
            continue
        covered = coverage(views, rows, cols, ranges, geo)
        cx, cy = cells_xy_m(geo, rows, cols)
        bearing = np.remainder(
            np.arctan2(cy[None, :] - vy, cx[None, :] - vx) - heading + math.pi, 2 * math.pi
        )
        centred = np.cos(np.clip((bearing - math.pi) / half, -1.0, 1.0) * math.pi / 2.0) ** 2
        confidence = VALUE_EDGE_CONFIDENCE + (1.0 - VALUE_EDGE_CONFIDENCE) * centred
        weight = (covered * confidence).mean(axis=1)
        order = np.argsort(-weight, kind="stable")[:VALUE_MAX_VIEWS]
        out.append([(int(i), round(float(weight[i]), 4)) for i in order if weight[i] >= VALUE_MIN_WEIGHT])
    return out
