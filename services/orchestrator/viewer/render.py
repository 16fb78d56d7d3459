"""The viewer's pictures: the frame with its detections, and the agent's map with its frontiers.

Plain numpy/cv2 on what the store and the mapper hold; no HTTP here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from objnav.map_picture import Image8
from services.orchestrator.pictures import COLOURS, map_image

MAP_SCALE = 2
"""Map cells are 5 cm: two pixels per cell keep a room readable."""
MAP_MARGIN_CELLS = 30
UNSCORED = (150, 150, 150)
BOX = (255, 200, 0)


def png(image_rgb: Image8) -> bytes:
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR))
    if not ok:  # cv2 failed on a valid uint8 image: nothing a caller can fix
        raise RuntimeError("PNG encoding failed")
    return encoded.tobytes()


def frame_picture(rgb: Image8, detections: Sequence[dict[str, Any]]) -> Image8:
    """The RGB frame (H, W, 3) with each detection's box and category."""
    image = np.ascontiguousarray(rgb.copy())
    for d in detections:
        x1, y1, x2, y2 = (round(float(v)) for v in d["box_xyxy_px"])
        cv2.rectangle(image, (x1, y1), (x2, y2), BOX, 2)
        label = f"{d['category']} {d.get('confidence', 0):.2f}"
        cv2.putText(
            image, label, (x1 + 2, max(12, y1 - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, BOX, 1, cv2.LINE_AA
        )
    return image


def _score_colour(score: float | None) -> tuple[int, int, int]:
    if score is None:
        return UNSCORED
    s = float(np.clip(score, 0.0, 1.0))
    return (int(255 * s), 60, int(255 * (1.0 - s)))  # blue (unlikely) to red (likely)


def frontier_cell(frontier_id: str) -> tuple[int, int]:
    """The cell a frontier id names (``r<row>c<col>``, the mapper's ids)."""
    row, _, col = frontier_id.lstrip("r").partition("c")
    return int(row), int(col)


def map_picture(
    layout: LayoutMap | None,
    path_xy_m: Sequence[Sequence[float]],
    decision: dict[str, Any] | None,
    goal: dict[str, Any] | None,
    geometry: MapGeometry,
) -> Image8:
    """The agent's map, its path, the frontiers of ``decision`` coloured by score (the chosen
    one ringed in green) and the current goal; cropped around what is mapped, 2 px per cell."""
    layout = layout or LayoutMap.empty(geometry)
    image = map_image(layout)
    cells = [geometry.cell_of(float(x), float(y)) for x, y in path_xy_m]
    points = np.array([(c, r) for r, c in cells], np.int32)
    if len(points) > 1:
        cv2.polylines(image, [points], False, COLOURS["path"], 1, cv2.LINE_AA)
    marks: list[tuple[int, int]] = list(cells[-1:])
    for f in (decision or {}).get("frontiers", []):
        row, col = frontier_cell(str(f["id"]))
        marks.append((row, col))
        cv2.circle(image, (col, row), 4, _score_colour(f.get("score")), -1)
        if f["id"] == decision.get("chosen"):  # type: ignore[union-attr]
            cv2.circle(image, (col, row), 8, COLOURS["goal"], 2)
    for goal_cell in (goal or {}).get("cells", [])[:1]:
        row, col = int(goal_cell[0]), int(goal_cell[1])
        marks.append((row, col))
        cv2.drawMarker(image, (col, row), COLOURS["goal"], cv2.MARKER_CROSS, 12, 2)
    if len(points):
        cv2.circle(image, (int(points[-1][0]), int(points[-1][1])), 4, COLOURS["agent"], -1)
    image = _crop(image, layout, marks)
    size = (image.shape[1] * MAP_SCALE, image.shape[0] * MAP_SCALE)
    scaled: Image8 = np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_NEAREST), np.uint8)
    return scaled


def _crop(image: Image8, layout: LayoutMap, marks: Sequence[tuple[int, int]]) -> Image8:
    rows, cols = np.nonzero(layout.explored | layout.obstacle)
    all_rows = np.concatenate([rows, np.array([m[0] for m in marks], dtype=rows.dtype)])
    all_cols = np.concatenate([cols, np.array([m[1] for m in marks], dtype=cols.dtype)])
    if all_rows.size == 0:
        centre = image.shape[0] // 2
        return image[centre - 60 : centre + 60, centre - 60 : centre + 60]
    r0 = max(int(all_rows.min()) - MAP_MARGIN_CELLS, 0)
    r1 = min(int(all_rows.max()) + MAP_MARGIN_CELLS, image.shape[0])
    c0 = max(int(all_cols.min()) - MAP_MARGIN_CELLS, 0)
    c1 = min(int(all_cols.max()) + MAP_MARGIN_CELLS, image.shape[1])
    return image[r0:r1, c0:c1]
