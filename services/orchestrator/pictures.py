"""Pictures of an episode: a top-down summary and an animation (RGB with detections beside the map).

Frames and the map are read from the store the services share (Redis or the in-process
store) after each step; nothing here is on the policy's path.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from PIL import Image

from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from objnav.map_picture import PALETTE_RGB, Image8, layout_image

RGB_SIZE_PX = (256, 192)
MAP_VIEW_CELLS = 240
"""The animation shows a 12 m square of the map around the agent."""
MAP_VIEW_PX = 192
FRAME_MS = 120
COLOURS = PALETTE_RGB
"""The pictures here are RGB: the one palette of :mod:`objnav.map_picture`, in RGB order."""


def map_image(layout: LayoutMap) -> Image8:
    """The layout map as RGB (H, W, 3): obstacles, explored floor, collision cells."""
    return layout_image(layout.explored, layout.obstacle, layout.collision, rgb=True)


def _draw_path(image: Image8, cells: Sequence[tuple[int, int]], offset: tuple[int, int] = (0, 0)) -> None:
    points = np.array([(c - offset[1], r - offset[0]) for r, c in cells], np.int32)
    if len(points) > 1:
        cv2.polylines(image, [points], False, COLOURS["path"], 1, cv2.LINE_AA)
    if len(points):
        cv2.circle(image, tuple(int(v) for v in points[-1]), 3, COLOURS["agent"], -1)


def summary_picture(
    sim_topdown_png: bytes | None,
    layout: LayoutMap | None,
    path_cells: Sequence[tuple[int, int]],
    decisions: Sequence[dict[str, Any]],
    geometry: MapGeometry,
) -> bytes:
    """The sim's house view (if any) beside the agent's map, its path and the frontiers it chose."""
    panels: list[Image8] = []
    if sim_topdown_png:
        house = cv2.imdecode(np.frombuffer(sim_topdown_png, np.uint8), cv2.IMREAD_COLOR)
        if house is not None:  # the sim's PNG always decodes; a broken one is left out
            panels.append(np.asarray(cv2.cvtColor(house, cv2.COLOR_BGR2RGB), np.uint8))
    if layout is not None:
        image = map_image(layout)
        _draw_path(image, path_cells)
        for decision in decisions:
            chosen = next(
                (f for f in decision.get("frontiers", []) if f["id"] == decision.get("chosen")), None
            )
            if chosen is None:
                continue
            row, col = _cell_of_id(str(chosen["id"]))
            cv2.drawMarker(image, (col, row), COLOURS["goal"], cv2.MARKER_CROSS, 9, 1)
            if chosen.get("score") is not None:
                cv2.putText(
                    image,
                    f"{chosen['score']:.2f}",
                    (col + 4, row - 4),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.35,
                    COLOURS["goal"],
                    1,
                    cv2.LINE_AA,
                )
        panels.append(_crop_to_content(image, layout))
    if not panels:
        panels.append(np.full((64, 64, 3), 255, np.uint8))
    height = max(p.shape[0] for p in panels)
    scaled = [
        cv2.resize(p, (int(p.shape[1] * height / p.shape[0]), height), interpolation=cv2.INTER_NEAREST)
        for p in panels
    ]
    ok, png = cv2.imencode(".png", cv2.cvtColor(cv2.hconcat(scaled), cv2.COLOR_RGB2BGR))
    return png.tobytes() if ok else b""


def _cell_of_id(frontier_id: str) -> tuple[int, int]:
    row, _, col = frontier_id.lstrip("r").partition("c")
    return int(row), int(col)


def _crop_to_content(image: Image8, layout: LayoutMap, margin: int = 20) -> Image8:
    rows, cols = np.nonzero(layout.explored | layout.obstacle)
    if rows.size == 0:
        return image
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin, image.shape[0])
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin, image.shape[1])
    return image[r0:r1, c0:c1]


class Animation:
    """Collects one small frame per step; ``save`` writes a GIF."""

    def __init__(self) -> None:
        self.frames: list[Image.Image] = []

    def add(
        self,
        rgb: Image8,
        detections: Sequence[dict[str, Any]],
        layout: LayoutMap | None,
        path_cells: Sequence[tuple[int, int]],
        caption: str,
    ) -> None:
        scale_x, scale_y = RGB_SIZE_PX[0] / rgb.shape[1], RGB_SIZE_PX[1] / rgb.shape[0]
        view = cv2.resize(rgb, RGB_SIZE_PX, interpolation=cv2.INTER_AREA)
        for det in detections:
            x1, y1, x2, y2 = det["box_xyxy_px"]
            p1, p2 = (int(x1 * scale_x), int(y1 * scale_y)), (int(x2 * scale_x), int(y2 * scale_y))
            cv2.rectangle(view, p1, p2, (255, 220, 0), 1)
            cv2.putText(
                view,
                det["category"],
                (p1[0] + 2, p1[1] + 10),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.33,
                (255, 220, 0),
                1,
                cv2.LINE_AA,
            )
        cv2.putText(
            view,
            caption,
            (4, RGB_SIZE_PX[1] - 6),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.35,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
        panel = np.full((MAP_VIEW_PX, MAP_VIEW_PX, 3), 235, np.uint8)
        if layout is not None and path_cells:
            row, col = path_cells[-1]
            half = MAP_VIEW_CELLS // 2
            r0, c0 = row - half, col - half
            full = map_image(layout)
            padded = np.pad(full, ((half, half), (half, half), (0, 0)), constant_values=235)
            crop = padded[
                r0 + half : r0 + half + MAP_VIEW_CELLS, c0 + half : c0 + half + MAP_VIEW_CELLS
            ].copy()
            _draw_path(crop, path_cells, offset=(r0, c0))
            panel = np.asarray(
                cv2.resize(crop, (MAP_VIEW_PX, MAP_VIEW_PX), interpolation=cv2.INTER_NEAREST), np.uint8
            )
        view = cv2.resize(view, (int(RGB_SIZE_PX[0] * MAP_VIEW_PX / RGB_SIZE_PX[1]), MAP_VIEW_PX))
        frame = Image.fromarray(cv2.hconcat([view, panel])).quantize(colors=128)
        self.frames.append(frame)

    def save(self, path: Path) -> None:
        if not self.frames:
            return
        buffer = io.BytesIO()
        self.frames[0].save(
            buffer,
            format="GIF",
            save_all=True,
            append_images=self.frames[1:],
            duration=FRAME_MS,
            loop=0,
            optimize=False,
        )
        path.write_bytes(buffer.getvalue())
