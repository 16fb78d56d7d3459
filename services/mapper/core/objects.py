"""Goal localisation: detection masks (or boxes) + depth -> object cells per category -> instances."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Camera, Detection, Pose
from objnav.contracts.masks import MaskRLE
from objnav.geometry import MapGeometry
from objnav.masks import mask_indices
from services.mapper.core.config import MapperConfig
from services.mapper.core.context import cells_xy_m
from services.mapper.core.projection import FloatArray, project_pixels


@dataclass
class ObjectCells:
    """Cells where one category was seen: flat cell index -> (best confidence, frame index)."""

    confidence: dict[int, float] = field(default_factory=dict)
    frame: dict[int, int] = field(default_factory=dict)

    def add(self, flat_cells: npt.NDArray[np.int64], confidence: float, frame: int) -> int:
        """Record cells; returns how many were new."""
        new = 0
        for cell in np.unique(flat_cells).tolist():
            best = self.confidence.get(cell)
            if best is None:
                new += 1
            if best is None or confidence > best:
                self.confidence[cell] = confidence
                self.frame[cell] = frame
        return new

    def to_json(self) -> dict[str, list[float] | list[int]]:
        cells = sorted(self.confidence)
        return {
            "cells": cells,
            "confidence": [round(self.confidence[c], 4) for c in cells],
            "frame": [self.frame[c] for c in cells],
        }

    @classmethod
    def from_json(cls, data: dict[str, list[float] | list[int]]) -> ObjectCells:
        cells = [int(c) for c in data["cells"]]
        return cls(
            dict(zip(cells, (float(v) for v in data["confidence"]), strict=True)),
            dict(zip(cells, (int(v) for v in data["frame"]), strict=True)),
        )


def _core_of_box(
    box_xyxy_px: tuple[float, float, float, float], fraction: float
) -> tuple[float, float, float, float]:
    x1, y1, x2, y2 = box_xyxy_px
    margin_x, margin_y = (x2 - x1) * (1 - fraction) / 2, (y2 - y1) * (1 - fraction) / 2
    return x1 + margin_x, y1 + margin_y, x2 - margin_x, y2 - margin_y


def mask_cells(
    depth_m: FloatArray,
    mask: MaskRLE,
    pose: Pose,
    camera: Camera,
    config: MapperConfig,
    exact: bool = True,
) -> npt.NDArray[np.int64]:
    """Flat map indices of the cells under a mask's pixels that have a depth reading.

    An ``exact`` mask (the simulator's own instance pixels) holds only the object, so every pixel
    with a reading in ``[min_depth_m, max_depth_m)`` is projected. A predicted mask (a segmentation
    model's) spills past the object's outline: onto the floor around it, the wall behind, and a
    coffee table in front of a couch. Its pixels pass the box rule's depth tests
    (:func:`object_pixels`), and only the connected group of cells most of them land on is kept
    (:func:`largest_cluster`). Pixels are subsampled evenly to at most ``object_max_pixels``; the
    mask must fit ``depth_m`` (the edge checks it).
    """
    geo = config.geometry
    flat_px = mask_indices(mask)
    stride = max(1, math.ceil(flat_px.size / config.object_max_pixels))
    flat_px = flat_px[::stride]
    d = depth_m.reshape(-1)[flat_px]
    valid = (d >= max(camera.min_depth_m, 1e-6)) & (d < camera.max_depth_m)
    if not valid.any():
        return np.zeros(0, np.int64)
    d = d[valid]
    rows_px, cols_px = np.divmod(flat_px[valid], depth_m.shape[1])
    x_m, y_m, z_m = project_pixels(d, rows_px.astype(np.float32), cols_px.astype(np.float32), pose, camera)
    if not exact:
        keep = object_pixels(d, z_m, config)
        x_m, y_m = x_m[keep], y_m[keep]
    flat = _flat_cells(geo, x_m, y_m)
    return flat if exact else largest_cluster(flat, geo)


def _flat_cells(geo: MapGeometry, x_m: FloatArray, y_m: FloatArray) -> npt.NDArray[np.int64]:
    """Flat map indices of the points (m, map frame) that fall on the map."""
    rows, cols = geo.cells_of(x_m, y_m)
    inside = geo.contains_cells(rows, cols)
    flat: npt.NDArray[np.int64] = rows[inside] * geo.size_cells + cols[inside]
    return flat


def object_pixels(depth_m: FloatArray, z_m: FloatArray, config: MapperConfig) -> npt.NDArray[np.bool_]:
    """Which of a detection's pixels (their depth readings and heights above the floor) are the
    object: those lower than ``object_min_height_m`` are floor; of the rest, those more than
    ``object_depth_band_m`` behind their median depth are background seen past the object's
    outline, and those more than ``object_depth_near_m`` in front of it are an occluder."""
    above_floor = z_m >= config.object_min_height_m
    if not above_floor.any():
        return above_floor
    offset_m = depth_m - np.median(depth_m[above_floor])
    keep: npt.NDArray[np.bool_] = (
        above_floor & (offset_m <= config.object_depth_band_m) & (offset_m >= -config.object_depth_near_m)
    )
    return keep


def detection_cells(
    depth_m: FloatArray, detection: Detection, pose: Pose, camera: Camera, config: MapperConfig
) -> npt.NDArray[np.int64]:
    """Flat map indices of the cells the detected object occupies (empty if no usable depth).

    With a mask, only its pixels (:func:`mask_cells`; tested like a box's unless its source is in
    ``exact_mask_sources``). Without one, the box rule: only the
    box's central part (``object_box_core``) is used. Its pixels with a reading
    are subsampled to at most ``object_max_pixels``; those lower than
    ``object_min_height_m`` are floor inside the box; of the rest, those more than
    ``object_depth_band_m`` behind their median depth are background seen past the object's
    outline, and those more than ``object_depth_near_m`` in front of it are an occluder
    (furniture between the camera and the object): all are dropped (:func:`object_pixels`).
    """
    if detection.mask is not None:
        exact = detection.source in config.exact_mask_sources
        return mask_cells(depth_m, detection.mask, pose, camera, config, exact=exact)
    geo = config.geometry
    height, width = depth_m.shape
    x1, y1, x2, y2 = _core_of_box(detection.box_xyxy_px, config.object_box_core)
    c0, c1 = max(math.floor(x1), 0), min(math.ceil(x2), width)
    r0, r1 = max(math.floor(y1), 0), min(math.ceil(y2), height)
    if c1 <= c0 or r1 <= r0:
        return np.zeros(0, np.int64)
    stride = max(1, math.ceil(math.sqrt((r1 - r0) * (c1 - c0) / config.object_max_pixels)))
    patch = depth_m[r0:r1:stride, c0:c1:stride]
    rows_px, cols_px = np.mgrid[r0:r1:stride, c0:c1:stride]
    valid = (patch >= max(camera.min_depth_m, 1e-6)) & (patch < camera.max_depth_m)
    if not valid.any():
        return np.zeros(0, np.int64)
    d = patch[valid]
    x_m, y_m, z_m = project_pixels(
        d, rows_px[valid].astype(np.float32), cols_px[valid].astype(np.float32), pose, camera
    )
    keep = object_pixels(d, z_m, config)
    return _flat_cells(geo, x_m[keep], y_m[keep])


@dataclass(frozen=True)
class Instance:
    category: str
    cells: int
    centroid: tuple[float, float]
    nearest_cell: tuple[int, int]
    distance_m: float
    max_confidence: float
    frames: list[int]
    outline: list[tuple[int, int]] | None = None
    """Its cells with a 4-neighbour outside it (row-major), when asked for: the goal region to plan to."""


def outline_cells(rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]) -> list[tuple[int, int]]:
    """The cells of a group that have a 4-neighbour outside it, in row-major order.

    Every traversable cell near the group is nearer to one of these than to any inner cell, so
    a goal region grown from them equals one grown from the whole group, for fewer cells.
    """
    top, left = int(rows.min()) - 1, int(cols.min()) - 1
    grid = np.zeros((int(rows.max()) - top + 2, int(cols.max()) - left + 2), np.uint8)
    grid[rows - top, cols - left] = 1
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    edge = (grid == 1) & (cv2.erode(grid, cross, borderType=cv2.BORDER_CONSTANT, borderValue=0) == 0)
    r, c = np.nonzero(edge)
    return [(int(a) + top, int(b) + left) for a, b in zip(r, c, strict=True)]


def _cluster_labels(
    rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64], link_cells: int
) -> npt.NDArray[np.int32]:
    """The connected group of each cell (8-connected, gaps of ``link_cells`` bridged)."""
    top, left = int(rows.min()) - link_cells, int(cols.min()) - link_cells
    grid = np.zeros(
        (int(rows.max()) - top + link_cells + 1, int(cols.max()) - left + link_cells + 1), np.uint8
    )
    grid[rows - top, cols - left] = 1
    kernel = np.ones((2 * link_cells + 1, 2 * link_cells + 1), np.uint8)
    _, labels = cv2.connectedComponents(cv2.dilate(grid, kernel), connectivity=8)
    cell_labels: npt.NDArray[np.int32] = labels[rows - top, cols - left].astype(np.int32)
    return cell_labels


def _labels(
    seen: ObjectCells, geo: MapGeometry, link_cells: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int32]]:
    """Flat cells, rows, cols and the instance label of each (8-connected, gaps bridged)."""
    flat = np.fromiter(seen.confidence, np.int64)
    rows, cols = np.divmod(flat, geo.size_cells)
    return flat, rows, cols, _cluster_labels(rows, cols, link_cells)


def largest_cluster(
    flat_cells: npt.NDArray[np.int64], geo: MapGeometry, link_cells: int = 1
) -> npt.NDArray[np.int64]:
    """The pixels' cells (one entry per projected pixel) of the connected group that most pixels
    fall in: a predicted mask's spill onto a separate piece of furniture (a blob on the coffee
    table in front of a couch) lands on cells apart from the object's and is dropped."""
    if flat_cells.size == 0:
        return flat_cells
    rows, cols = np.divmod(flat_cells, geo.size_cells)
    labels = _cluster_labels(rows, cols, link_cells)
    kept: npt.NDArray[np.int64] = flat_cells[labels == np.bincount(labels).argmax()]
    return kept


def instances(
    category: str,
    seen: ObjectCells,
    agent_xy_m: tuple[float, float],
    geo: MapGeometry,
    link_cells: int = 1,
    outline: bool = False,
) -> list[Instance]:
    """Connected groups (8-connectivity, gaps of ``link_cells`` bridged) of a category's cells.

    Sorted nearest first (straight-line distance from the agent to the group's nearest cell);
    with ``outline``, each carries its :func:`outline_cells`.
    """
    if not seen.confidence:
        return []
    flat, rows, cols, cell_label = _labels(seen, geo, link_cells)
    conf = np.fromiter(seen.confidence.values(), float, len(flat))
    frame = np.fromiter(seen.frame.values(), np.int64, len(flat))
    ax, ay = agent_xy_m
    out = []
    for label in np.unique(cell_label).tolist():
        members = cell_label == label
        r, c = rows[members], cols[members]
        x_m, y_m = cells_xy_m(geo, r, c)
        dist = np.hypot(x_m - ax, y_m - ay)
        k = int(np.argmin(dist))
        out.append(
            Instance(
                category=category,
                cells=int(members.sum()),
                centroid=(float(r.mean()), float(c.mean())),
                nearest_cell=(int(r[k]), int(c[k])),
                distance_m=float(dist[k]),
                max_confidence=float(conf[members].max()),
                frames=sorted(set(frame[members].tolist())),
                outline=outline_cells(r, c) if outline else None,
            )
        )
    out.sort(key=lambda i: i.distance_m)
    return out


def forget_instance(seen: ObjectCells, cell: tuple[int, int], geo: MapGeometry, link_cells: int = 1) -> int:
    """Remove the instance (as :func:`instances` groups them) holding ``cell``; cells removed (0: none)."""
    flat_cell = cell[0] * geo.size_cells + cell[1]
    if flat_cell not in seen.confidence:
        return 0
    flat, _, _, labels = _labels(seen, geo, link_cells)
    doomed = flat[labels == labels[int(np.flatnonzero(flat == flat_cell)[0])]].tolist()
    for c in doomed:
        del seen.confidence[c]
        del seen.frame[c]
    return len(doomed)


@dataclass(frozen=True)
class LocalisedCells:
    """Where one detection landed: see :class:`objnav.contracts.mapper.LocalisedDetection`."""

    index: int
    category: str
    confidence: float
    cells: int
    nearest_range_m: float
    nearest_xy_m: tuple[float, float]
    centroid_xy_m: tuple[float, float]


def localise(
    index: int, category: str, confidence: float, flat: npt.NDArray[np.int64], pose: Pose, geo: MapGeometry
) -> LocalisedCells:
    cells = np.unique(flat)
    x_m, y_m = cells_xy_m(geo, *np.divmod(cells, geo.size_cells))
    dist = np.hypot(x_m - pose.x_m, y_m - pose.y_m)
    k = int(np.argmin(dist))
    return LocalisedCells(
        index=index,
        category=category,
        confidence=confidence,
        cells=int(cells.size),
        nearest_range_m=round(float(dist[k]), 3),
        nearest_xy_m=(round(float(x_m[k]), 3), round(float(y_m[k]), 3)),
        centroid_xy_m=(round(float(x_m.mean()), 3), round(float(y_m.mean()), 3)),
    )


def integrate_detections(
    objects: dict[str, ObjectCells],
    depth_m: FloatArray,
    detections: Sequence[Detection],
    pose: Pose,
    camera: Camera,
    frame: int,
    config: MapperConfig,
    localised: list[LocalisedCells] | None = None,
) -> tuple[dict[str, int], list[str]]:
    """Add each detection's cells to ``objects``; returns new cells per category and skip reasons.

    ``localised``: when given, receives where each detection with cells landed, in order."""
    added: dict[str, int] = {}
    skipped: list[str] = []
    for i, det in enumerate(detections):
        flat = detection_cells(depth_m, det, pose, camera, config)
        if len(flat) == 0:
            where = "under its mask" if det.mask is not None else "inside its box"
            skipped.append(f"detection {i} ({det.category}): no depth reading {where}")
            continue
        if localised is not None:
            localised.append(localise(i, det.category, det.confidence, flat, pose, config.geometry))
        added[det.category] = added.get(det.category, 0) + objects.setdefault(
            det.category, ObjectCells()
        ).add(flat, det.confidence, frame)
    return added, skipped
