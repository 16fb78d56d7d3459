"""The shipped segmentation weights outline the objects they find in a rendered house.

One full turn (12 frames) at the start of an episode in a validation house the detector never
trained on, through the detector clients a user runs (the default runtime: their ONNX export on
CPU). Ground truth gives each goal-category instance's visible pixels; the weights' masks must lie
on them, which a box (it also covers floor, wall and what stands in front) cannot. Quality on
whole frame sets is measured by ``objnav detector eval`` (weights/PROVENANCE.md), not here.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.common import GOAL_CATEGORIES, Action, Detection
from objnav.masks import bool_of
from objnav.memory_store import MemoryStore
from services.detector.local import LocalDetectorClient
from services.detector.settings import WEIGHTS_DIR, BackendKind, DetectorSettings
from services.sim.local import LocalSimClient
from services.sim.settings import SimSettings

pytestmark = pytest.mark.slow
SEGMENT_WEIGHTS = WEIGHTS_DIR / "yolov8n-seg-objnav.pt"
SCENE = "procgen:100003"  # a VALIDATION seed: no detector weights trained on it
MIN_PIXELS = 1500  # instances large enough to outline (about 40 x 40 px)


def _frames(tmp_path: Path) -> Iterator[tuple[list[Detection], list[Detection]]]:
    """Ground truth's and the weights' detections of each frame of one turn."""
    store = MemoryStore()
    sim = LocalSimClient(SimSettings(), store)  # type: ignore[arg-type]
    truth = LocalDetectorClient.from_settings(DetectorSettings(backend=BackendKind.GROUND_TRUTH), store)
    settings = DetectorSettings(weights=SEGMENT_WEIGHTS, onnx_cache_dir=tmp_path)
    yolo = LocalDetectorClient.from_settings(settings, store)
    try:
        step = sim.create_episode(SCENE, "bed", 0)
        for _ in range(12):
            yield truth.detect(step.frame_key).detections, yolo.detect(step.frame_key).detections
            step = sim.act(step.episode_id, Action.TURN_LEFT, step.step)
    finally:
        sim.close()


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_segmentation_weights_are_shipped_and_say_so() -> None:
    assert SEGMENT_WEIGHTS.is_file(), f"{SEGMENT_WEIGHTS} missing"
    assert SEGMENT_WEIGHTS.stat().st_size < 16 * 1024 * 1024
    assert SEGMENT_WEIGHTS.name in (WEIGHTS_DIR / "PROVENANCE.md").read_text()


def test_shipped_segmentation_masks_lie_on_the_objects_they_find(tmp_path: Path) -> None:
    instances = outlined = 0
    precisions: list[float] = []
    box_fills: list[float] = []
    for truths, found in _frames(tmp_path):
        assert all(d.mask is not None for d in found), "segmentation weights send every detection's mask"
        for true in truths:
            if true.category not in GOAL_CATEGORIES or true.mask is None:
                continue
            true_px = bool_of(true.mask)
            if true_px.sum() < MIN_PIXELS:
                continue
            instances += 1
            same = [bool_of(d.mask) for d in found if d.category == true.category and d.mask is not None]
            best = max(same, key=lambda m: _iou(m, true_px), default=None)
            if best is None or _iou(best, true_px) < 0.5:
                continue
            outlined += 1
            precisions.append(float((best & true_px).sum() / max(best.sum(), 1)))
            x1, y1, x2, y2 = (int(v) for v in true.box_xyxy_px)
            box_fills.append(float(true_px[y1:y2, x1:x2].mean()))
    assert instances >= 3, "the turn should show a few goal-category objects"
    assert outlined >= 0.6 * instances, f"{outlined} of {instances} instances outlined with mask IoU >= 0.5"
    # the masks' pixels are the object's, more so than its own tight box's pixels
    assert np.median(precisions) >= 0.8
    assert np.median(precisions) > np.median(box_fills)
