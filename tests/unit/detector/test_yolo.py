"""The YOLO backend on weights trained by the test itself (never the shipped ones)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.detector.core.backend import FrameData, WeightsError
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
from services.detector.evaluation import iou_matrix
from services.detector.training import export_onnx
from tests.unit.detector.synthetic import NAMES, SIDE_PX, draw

pytestmark = pytest.mark.slow
HELD_OUT = 5000  # seed offset of images no training saw


def backend(weights: Path, conf: float = 0.25) -> YoloBackend:
    b = YoloBackend(weights, build_aliases(), confidence_threshold=conf, image_size_px=SIDE_PX, device="cpu")
    b.load()
    return b


def test_missing_weights_say_where_and_what_to_do(tmp_path: Path) -> None:
    b = YoloBackend(tmp_path / "nope.pt", build_aliases(), 0.5, 320)
    with pytest.raises(WeightsError, match=r"nope\.pt"):
        b.load()
    assert b.load_error is not None and "objnav detector train" in b.load_error


def test_garbage_weights_are_a_load_error_not_a_crash(tmp_path: Path) -> None:
    path = tmp_path / "broken.pt"
    path.write_bytes(b"this is not a checkpoint")
    b = YoloBackend(path, build_aliases(), 0.5, 320)
    with pytest.raises(WeightsError, match=r"broken\.pt"):
        b.load()


def test_class_names_come_from_the_weights_and_map_to_objnav(tiny_weights: Path) -> None:
    assert backend(tiny_weights).class_map() == {"chair": "chair", "sofa": "couch"}


def test_trained_model_finds_the_rectangle_with_the_right_category(tiny_weights: Path) -> None:
    b = backend(tiny_weights)
    frames, truths = [], []
    for i in range(8):
        rgb, cls, box = draw(i, HELD_OUT)
        frames.append(FrameData(rgb=rgb))
        truths.append(({"chair": "chair", "sofa": "couch"}[NAMES[cls]], box))
    results = b.detect_batch(frames)
    assert len(results) == 8
    correct = 0
    for dets, (category, box) in zip(results, truths, strict=True):
        for d in dets:
            x1, y1, x2, y2 = d.box_xyxy_px
            assert 0 <= x1 < x2 <= SIDE_PX and 0 <= y1 < y2 <= SIDE_PX
            assert d.source == tiny_weights.stem and 0.25 <= d.confidence <= 1.0
        if dets:
            best = max(dets, key=lambda d: d.confidence)
            iou = iou_matrix(np.array([best.box_xyxy_px]), np.array([box], float))[0, 0]
            correct += int(best.category == category and iou >= 0.5)
    # Red is chair and blue is sofa: feeding RGB as BGR would swap every category.
    assert correct >= 6, results


def test_higher_threshold_never_adds_detections(tiny_weights: Path) -> None:
    frames = [FrameData(rgb=draw(i, HELD_OUT)[0]) for i in range(4)]
    low = backend(tiny_weights, 0.05).detect_batch(frames)
    high = backend(tiny_weights, 0.6).detect_batch(frames)
    assert all(len(h) <= len(lo) for h, lo in zip(high, low, strict=True))
    assert all(d.confidence >= 0.6 for dets in high for d in dets)


def test_onnx_export_gives_the_same_detections(tiny_weights: Path, tmp_path: Path) -> None:
    onnx = export_onnx(tiny_weights, tmp_path / "tiny.onnx", SIDE_PX)
    frames = [FrameData(rgb=draw(i, HELD_OUT)[0]) for i in range(6)]
    torch_dets = backend(tiny_weights).detect_batch(frames)
    onnx_backend = backend(onnx)
    assert onnx_backend.class_map() == {"chair": "chair", "sofa": "couch"}
    onnx_dets = onnx_backend.detect_batch(frames)
    for a, b in zip(torch_dets, onnx_dets, strict=True):
        assert [d.category for d in a] == [d.category for d in b]
        for da, db in zip(a, b, strict=True):
            assert abs(da.confidence - db.confidence) < 0.02
            np.testing.assert_allclose(da.box_xyxy_px, db.box_xyxy_px, atol=1.0)
