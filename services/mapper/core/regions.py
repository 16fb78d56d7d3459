"""Rooms of the explored map: connected free space cut at doorways (pure numpy and OpenCV).

A doorway is where the free space narrows: the distance from a free cell to the nearest
obstacle or unexplored cell (its clearance) is at most half a door's width there. The cells
with more clearance than that fall apart into one *core* per room; every other explored free
cell joins the core it reaches first by growing through free space (corridors narrower than a
door join the room they open onto). Object cells, which lie on obstacles, take the region of
the free space right beside them.

This is the region a frontier "opens from" (issue 18): the explored room on the near side of
its chain, described by the objects localised in it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

BoolGrid = npt.NDArray[np.bool_]
LabelGrid = npt.NDArray[np.int32]
"""0: no region; 1..N: region ids."""

_SQUARE_3 = np.ones((3, 3), np.uint8)
COARSE = 2
"""Rooms are found on 10 cm cells (4x fewer than the map's): doors and rooms are far larger."""


@dataclass(frozen=True)
class RegionConfig:
    door_half_width_m: float = 0.5
    """Free space with at most this clearance separates rooms (doors up to 1 m wide)."""
    min_core_m2: float = 0.5
    """Cores smaller than this are not rooms (a gap behind furniture, a niche)."""
    grow_m: float = 2.5
    """Free cells farther than this (through free space) from every core stay without a region."""
    object_reach_m: float = 0.5
    """An object cell takes the region of free space at most this far from it."""


@dataclass(frozen=True)
class Regions:
    labels: LabelGrid
    """Region of every explored free cell (the map's shape)."""
    object_labels: LabelGrid
    """``labels`` grown ``object_reach_m`` into obstacles: the region of an object cell."""
    areas_m2: dict[int, float]
    """Explored free area of each region."""


def segment_regions(
    explored: BoolGrid, obstacle: BoolGrid, cell_size_m: float, config: RegionConfig | None = None
) -> Regions:
    config = config or RegionConfig()
    free = explored & ~obstacle
    labels = np.zeros(free.shape, np.int32)
    if not free.any():
        return Regions(labels, labels.copy(), {})
    rows, cols = np.nonzero(free)
    margin = int(np.ceil(config.object_reach_m / cell_size_m)) + 2
    top, left = max(int(rows.min()) - margin, 0), max(int(cols.min()) - margin, 0)
    bottom = min(int(rows.max()) + margin + 1, free.shape[0])
    right = min(int(cols.max()) + margin + 1, free.shape[1])
    window = np.s_[top:bottom, left:right]
    local = _segment_coarse(free[window], cell_size_m, config)
    labels[window] = local
    grown = labels.copy()
    grown[window] = _grow(local, np.ones(local.shape, bool), round(config.object_reach_m / cell_size_m))
    ids, counts = np.unique(local[local > 0], return_counts=True)
    areas = {int(i): float(n) * cell_size_m**2 for i, n in zip(ids, counts, strict=True)}
    return Regions(labels, grown, areas)


def _segment_coarse(free: BoolGrid, cell_size_m: float, config: RegionConfig) -> LabelGrid:
    """``_segment`` on cells ``COARSE`` times larger (a cell is free when most of it is), labels
    brought back to the fine grid and spread over the fine free cells the coarse grid missed."""
    h, w = free.shape
    pad_h, pad_w = -h % COARSE, -w % COARSE
    padded = np.pad(free, ((0, pad_h), (0, pad_w)))
    share = padded.reshape(padded.shape[0] // COARSE, COARSE, -1, COARSE).mean(axis=(1, 3))
    coarse = _segment(share >= 0.5, cell_size_m * COARSE, config)
    fine = np.repeat(np.repeat(coarse, COARSE, axis=0), COARSE, axis=1)[:h, :w]
    return _grow(np.where(free, fine, 0).astype(np.int32), free, 2 * COARSE)


def _segment(free: BoolGrid, cell_size_m: float, config: RegionConfig) -> LabelGrid:
    clearance_cells = cv2.distanceTransform(np.pad(free, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    cores = (clearance_cells > config.door_half_width_m / cell_size_m).astype(np.uint8)
    count, core_labels, stats, _ = cv2.connectedComponentsWithStats(cores, connectivity=4)
    min_cells = config.min_core_m2 / cell_size_m**2
    keep = np.zeros(count, np.int32)
    next_id = 1
    for label in range(1, count):
        if stats[label, cv2.CC_STAT_AREA] >= min_cells:
            keep[label] = next_id
            next_id += 1
    seeds = keep[core_labels]
    return _grow(seeds, free, round(config.grow_m / cell_size_m))


def _grow(seeds: LabelGrid, allowed: BoolGrid, steps: int) -> LabelGrid:
    """Labels spread one cell per step (8-connected) into ``allowed`` cells without one.

    Where two regions meet, the higher id takes the contested cell (grey dilation is a max):
    the cut falls within a cell or two of the narrowest point either way.
    """
    labels = np.where(allowed, seeds, 0).astype(np.int32)
    if steps <= 0 or not labels.any():
        return labels
    as_float = labels.astype(np.float32)  # cv2.dilate has no int32; ids stay exact below 2**24
    for _ in range(steps):
        spread = cv2.dilate(as_float, _SQUARE_3)
        fill = allowed & (as_float == 0) & (spread > 0)
        if not fill.any():
            break
        as_float[fill] = spread[fill]
    grown: LabelGrid = as_float.astype(np.int32)
    return grown


def region_near(
    labels: LabelGrid, rows: npt.NDArray[np.integer], cols: npt.NDArray[np.integer], reach_cells: int = 3
) -> int | None:
    """The region most of the cells within ``reach_cells`` of the given cells belong to."""
    if len(rows) == 0:
        return None
    size_r, size_c = labels.shape
    top = max(int(np.min(rows)) - reach_cells, 0)
    left = max(int(np.min(cols)) - reach_cells, 0)
    bottom = min(int(np.max(rows)) + reach_cells + 1, size_r)
    right = min(int(np.max(cols)) + reach_cells + 1, size_c)
    mask = np.zeros((bottom - top, right - left), np.uint8)
    mask[np.asarray(rows) - top, np.asarray(cols) - left] = 1
    kernel = np.ones((2 * reach_cells + 1, 2 * reach_cells + 1), np.uint8)
    near = cv2.dilate(mask, kernel) > 0
    found = labels[top:bottom, left:right][near]
    found = found[found > 0]
    if found.size == 0:
        return None
    return int(np.bincount(found).argmax())
