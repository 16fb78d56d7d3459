"""Frontiers of the explored area, as in L3MVN / the thesis (see shared PROTOCOL.md).

On the local window around the agent: ``inRange(explored, 0.1, 1)``, close 5x5,
the largest external contour drawn 1 cell thick, a 2-cell border cleared, minus
the obstacles dilated 3x3; 8-connected chains of more than 4 cells; each chain's
candidate cell gets its FMM path distance from the agent; keep 0.5 m < d < 5 m;
cost-utility = size + 8 if d < 3 m; the best 4.

The path distance is the planner's: around obstacles grown by the agent's radius and collision
cells, to the candidate or to a cell of its goal region (:func:`candidate_distance_cells`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import skfmm

from objnav.grids import BoolGrid, dilate, nearest_cell
from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig

ESCAPE_CELLS = 20
"""An agent inside grown obstacles starts its paths from the nearest free cell up to this far (1 m),
as the planner does."""


@dataclass(frozen=True)
class FrontierChain:
    """One kept frontier, in full-map cells."""

    rank: int
    cell: tuple[int, int]
    """Candidate cell: the chain cell nearest to the chain's centroid (always on the chain)."""
    centroid: tuple[float, float]
    rows: npt.NDArray[np.int64]
    cols: npt.NDArray[np.int64]
    distance_m: float
    utility: float

    @property
    def size_cells(self) -> int:
        return len(self.rows)


def local_window(size_cells: int, local_size: int, agent_cell: tuple[int, int]) -> tuple[int, int]:
    """Top-left cell of the ``local_size`` square centred on the agent, kept inside the map."""
    half = local_size // 2
    top = min(max(agent_cell[0] - half, 0), size_cells - local_size)
    left = min(max(agent_cell[1] - half, 0), size_cells - local_size)
    return top, left


def frontier_edges(explored: BoolGrid, obstacle: BoolGrid, config: MapperConfig) -> BoolGrid:
    """Frontier cells of a window: the explored area's outline, away from obstacles.

    Parameters
    ----------
    explored, obstacle : ndarray of shape (L, L), bool (the local window)
    """
    free = cv2.inRange(explored.astype(np.uint8), 1, 1)  # inRange(explored, 0.1, 1) of a 0/1 map
    k = config.frontier_close_kernel_cells
    free = cv2.morphologyEx(free, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    contours, _ = cv2.findContours(free, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    edges = np.zeros(explored.shape, np.uint8)
    if not contours:
        return edges.astype(bool)
    largest = max(contours, key=cv2.contourArea)
    # Drawn as one closed polyline; L3MVN passes the bare point array, which draws only the
    # approximated contour's vertices - a quirk we do not reproduce.
    cv2.drawContours(edges, [largest], -1, 1, 1)
    b = config.frontier_border_cells
    edges[:b, :] = 0
    edges[-b:, :] = 0
    edges[:, :b] = 0
    edges[:, -b:] = 0
    k = config.frontier_obstacle_kernel_cells
    near_obstacle = cv2.dilate(obstacle.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    return (edges > 0) & ~near_obstacle


def path_distance_cells(
    blocked: BoolGrid, start: tuple[int, int], max_cells: float
) -> npt.NDArray[np.float64]:
    """FMM geodesic distance (cells) from ``start`` over ``~blocked``; ``inf`` beyond ``max_cells``.

    Only a square of half-size ``max_cells`` around the start is solved: a path
    shorter than ``max_cells`` cannot leave it, so distances below the cut-off
    are exact and the solve is ~5x cheaper than on the whole window.
    """
    rows, cols = blocked.shape
    reach = int(np.ceil(max_cells)) + 2
    r0, r1 = max(start[0] - reach, 0), min(start[0] + reach + 1, rows)
    c0, c1 = max(start[1] - reach, 0), min(start[1] + reach + 1, cols)
    sub_blocked = blocked[r0:r1, c0:c1].copy()
    sr, sc = start[0] - r0, start[1] - c0
    sub_blocked[max(sr - 1, 0) : sr + 2, max(sc - 1, 0) : sc + 2] = False  # the agent stands here
    phi = np.ones(sub_blocked.shape)
    phi[sr, sc] = -1.0  # the zero level set sits half a cell around the start
    out = np.full(blocked.shape, np.inf)
    try:
        dist = skfmm.distance(np.ma.MaskedArray(phi, sub_blocked), dx=1.0, narrow=max_cells)
    except ValueError:  # no zero contour reachable (fully blocked)
        return out
    solved = np.ma.filled(dist.astype(float), np.inf) + 0.5
    solved[sr, sc] = 0.0
    solved[solved > max_cells] = np.inf
    out[r0:r1, c0:c1] = solved
    return out


@lru_cache(maxsize=8)
def _offsets(radius_cells: int) -> npt.NDArray[np.float64]:
    """Euclidean length (cells) of each offset within ``radius_cells``; ``inf`` outside the disk."""
    r = np.arange(-radius_cells, radius_cells + 1)
    length = np.hypot(r[:, None], r[None, :])
    length[length > radius_cells] = np.inf
    return length


def candidate_distance_cells(
    distance: npt.NDArray[np.float64], cell: tuple[int, int], goal_radius_cells: int
) -> float:
    """Path length (cells) to ``cell``: the least ``distance`` over its goal region (the disk of
    ``goal_radius_cells``) plus the straight stretch from there. Where the candidate itself is free
    and the way is open this is ``distance[cell]``; a candidate inside grown obstacles (against a
    wall) is measured to where the planner would reach it."""
    r, c = cell
    rows, cols = distance.shape
    k = goal_radius_cells
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, rows), max(c - k, 0), min(c + k + 1, cols)
    offsets = _offsets(k)[r0 - r + k : r1 - r + k, c0 - c + k : c1 - c + k]
    return float(np.min(distance[r0:r1, c0:c1] + offsets))


def agent_start(blocked: BoolGrid, agent: tuple[int, int]) -> tuple[tuple[int, int], float] | None:
    """Where paths start (the agent's cell, or the nearest free cell within ``ESCAPE_CELLS`` when
    the agent stands in grown obstacles) and the straight distance to it; None when none is free."""
    if not blocked[agent]:
        return agent, 0.0
    free = nearest_cell(~blocked, agent)
    if free is None:
        return None
    gap = math.dist(free, agent)
    return (free, gap) if gap <= ESCAPE_CELLS else None


def find_frontiers(
    layout: LayoutMap, agent_cell: tuple[int, int], config: MapperConfig, beyond_range: bool = False
) -> list[FrontierChain]:
    """The best ``frontier_count`` frontiers in the local window around ``agent_cell``.

    ``beyond_range``: instead, the ``frontier_count`` nearest of those the thesis's rule leaves out
    for being ``frontier_max_distance_m`` or more away (any path within the window), nearest first,
    utility = size: where the agent goes when nothing in range is left (the orchestrator's
    fallback, docs/mapper.md). If no frontier at all can be reached around the agent-radius
    obstacles, the nearest ones around obstacles grown by ``frontier_narrow_radius_cells`` (a door
    the map draws too narrow)."""
    size = layout.geometry.size_cells
    local = min(config.local_size_cells, size)
    top, left = local_window(size, local, agent_cell)
    window = np.s_[top : top + local, left : left + local]
    obstacle = layout.obstacle[window] | layout.collision[window]
    edges = frontier_edges(layout.explored[window], obstacle, config)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(edges.astype(np.uint8), connectivity=8)
    big = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] > config.frontier_max_dropped_area_cells]
    if not big:
        return []
    cell_m = config.cell_size_m
    solve_cells = 2.0 * local if beyond_range else config.frontier_max_distance_m / cell_m
    radii = [config.frontier_path_obstacle_radius_cells]
    if beyond_range and config.frontier_narrow_radius_cells < radii[0]:
        radii.append(config.frontier_narrow_radius_cells)  # only if nothing is reachable otherwise
    candidates: list[Candidate] = []
    agent = (agent_cell[0] - top, agent_cell[1] - left)
    chains = [_chain(labels, stats, label) for label in big]
    for radius in radii:
        distance = _path_distance(layout, window, agent, radius, solve_cells)
        if distance is None:  # no free cell to start from: perhaps around the smaller dilation
            continue
        # Through a narrow passage, any frontier counts, however near: nothing else is reachable.
        narrow = radius != radii[0]
        found = (_candidate(chain, distance, config, beyond_range, narrow) for chain in chains)
        candidates = [c for c in found if c is not None]
        if candidates:
            break
    candidates.sort(key=(lambda c: (c[1], -c[0])) if beyond_range else (lambda c: (-c[0], c[1])))
    return [
        FrontierChain(
            rank=rank,
            cell=(cell[0] + top, cell[1] + left),
            centroid=(centroid[0] + top, centroid[1] + left),
            rows=rows.astype(np.int64) + top,
            cols=cols.astype(np.int64) + left,
            distance_m=d_m,
            utility=float(utility),
        )
        for rank, (utility, d_m, cell, centroid, rows, cols) in enumerate(candidates[: config.frontier_count])
    ]


Cells = npt.NDArray[np.intp]
Candidate = tuple[float, float, tuple[int, int], tuple[float, float], Cells, Cells]
"""utility, path distance (m), candidate cell, centroid, chain rows, chain cols (window cells)."""


def _path_distance(
    layout: LayoutMap,
    window: tuple[slice, slice],
    agent: tuple[int, int],
    radius_cells: int,
    solve_cells: float,
) -> npt.NDArray[np.float64] | None:
    """Path distance (cells) from the agent over the window, around obstacles grown by
    ``radius_cells`` and collision cells (the planner's traversable cells); None if the agent
    has no free cell to start from."""
    blocked = dilate(layout.obstacle[window], radius_cells)
    blocked |= layout.collision[window]
    start = agent_start(blocked, agent)
    if start is None:
        return None
    return path_distance_cells(blocked, start[0], solve_cells - start[1]) + start[1]


Chain = tuple[tuple[int, int], tuple[float, float], Cells, Cells]
"""A chain's candidate cell, centroid, rows and cols (window cells)."""


def _chain(labels: npt.NDArray[Any], stats: npt.NDArray[Any], label: int) -> Chain:
    """The cells of chain ``label`` and its candidate: the chain cell nearest its centroid."""
    x, y, w, h = (int(v) for v in stats[label, :4])
    rows, cols = np.nonzero(labels[y : y + h, x : x + w] == label)
    rows, cols = rows + y, cols + x
    centroid = (float(rows.mean()), float(cols.mean()))
    nearest = int(np.argmin((rows - centroid[0]) ** 2 + (cols - centroid[1]) ** 2))
    return (int(rows[nearest]), int(cols[nearest])), centroid, rows, cols


def _candidate(
    chain: Chain,
    distance: npt.NDArray[np.float64],
    config: MapperConfig,
    beyond_range: bool,
    narrow: bool = False,
) -> Candidate | None:
    """The chain's candidate, or None if its distance is out of the query's range
    (``narrow``: any distance over ``frontier_min_distance_m``)."""
    cell, centroid, rows, cols = chain
    d_cells = candidate_distance_cells(distance, cell, config.frontier_path_goal_radius_cells)
    d_m = d_cells * config.cell_size_m
    if beyond_range:
        lowest_m = config.frontier_min_distance_m if narrow else config.frontier_max_distance_m
        if not lowest_m <= d_m < np.inf:
            return None
        return float(len(rows)), d_m, cell, centroid, rows, cols
    if not config.frontier_min_distance_m < d_m < config.frontier_max_distance_m:
        return None
    utility = len(rows) + (config.frontier_near_bonus if d_m < config.frontier_near_m else 0.0)
    return utility, d_m, cell, centroid, rows, cols
