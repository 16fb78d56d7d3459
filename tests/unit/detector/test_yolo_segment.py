"""The YOLO backend on segmentation weights trained by the test itself (never shipped ones): each
detection carries its instance's mask, on PyTorch and on onnxruntime alone, and weights of the
wrong task are refused by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objnav.masks import bool_of, mask_problem
from services.detector.core.backend import FrameData, WeightsError
from services.detector.core.runtime import Runtime
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import Task, YoloBackend
from services.detector.evaluation import evaluate
from services.detector.training import export_onnx
from tests.unit.detector.synthetic import NAMES, SIDE_PX, draw_disc, write_segment_dataset

pytestmark = pytest.mark.slow
HELD_OUT = 5000  # seed offset of images no training saw
CATEGORY = {"chair": "chair", "sofa": "couch"}


def backend(weights: Path, **kwargs: object) -> YoloBackend:
    b = YoloBackend(weights, build_aliases(), 0.25, SIDE_PX, device="cpu", **kwargs)  # type: ignore[arg-type]
    b.load()
    return b


def _best_masks(
    b: YoloBackend, count: int = 8
) -> list[tuple[np.ndarray | None, np.ndarray, str, str | None]]:
    """(predicted mask of the most confident detection, true mask, true category, its category)."""
    out = []
    for i in range(count):
        rgb, cls, truth = draw_disc(i, HELD_OUT)
        (dets,) = b.detect_batch([FrameData(rgb=rgb)])
        best = max(dets, key=lambda d: d.confidence, default=None)
        mask = None if best is None or best.mask is None else bool_of(best.mask)
        out.append((mask, truth, CATEGORY[NAMES[cls]], None if best is None else best.category))
    return out


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_segmentation_weights_give_each_detection_the_mask_of_its_object(tiny_segment_weights: Path) -> None:
    b = backend(tiny_segment_weights)
    assert b.task == "segment" and b.has_masks
    good = 0
    for mask, truth, category, found in _best_masks(b):
        if mask is None:
            continue
        assert mask.shape == (SIDE_PX, SIDE_PX)
        # an ellipse leaves a fifth of its box empty: a box-shaped mask scores under 0.8 on both
        precision = float((mask & truth).sum() / max(mask.sum(), 1))
        good += int(found == category and iou(mask, truth) >= 0.8 and precision >= 0.9)
    assert good >= 6


def test_every_mask_fits_its_frame_and_lies_inside_its_box(tiny_segment_weights: Path) -> None:
    b = backend(tiny_segment_weights)
    frames = [FrameData(rgb=draw_disc(i, HELD_OUT)[0]) for i in range(6)]
    detections = [d for dets in b.detect_batch(frames) for d in dets]
    assert detections
    for d in detections:
        assert d.mask is not None and mask_problem(d.mask, SIDE_PX, SIDE_PX) is None
        rows, cols = np.nonzero(bool_of(d.mask))
        x1, y1, x2, y2 = d.box_xyxy_px
        assert cols.min() >= int(x1) and cols.max() < x2 + 1 and rows.min() >= int(y1) and rows.max() < y2 + 1


def test_onnxruntime_alone_gives_the_masks_pytorch_gives(tiny_segment_weights: Path, tmp_path: Path) -> None:
    onnx = export_onnx(tiny_segment_weights, tmp_path / "seg.onnx", SIDE_PX)
    on_onnx = backend(onnx)
    assert on_onnx.runtime == Runtime.ONNX and on_onnx.task == "segment" and on_onnx.has_masks
    frames = [FrameData(rgb=draw_disc(i, HELD_OUT)[0]) for i in range(6)]
    compared = 0
    for a, b in zip(
        backend(tiny_segment_weights).detect_batch(frames), on_onnx.detect_batch(frames), strict=True
    ):
        assert [d.category for d in a] == [d.category for d in b]
        for da, db in zip(a, b, strict=True):
            np.testing.assert_allclose(da.box_xyxy_px, db.box_xyxy_px, atol=1.0)
            assert da.mask is not None and db.mask is not None
            assert iou(bool_of(da.mask), bool_of(db.mask)) >= 0.9
            compared += 1
    assert compared >= 4


def test_masks_off_sends_the_boxes_alone(tiny_segment_weights: Path) -> None:
    b = backend(tiny_segment_weights, masks=False)
    (dets,) = b.detect_batch([FrameData(rgb=draw_disc(0, HELD_OUT)[0])])
    assert dets and all(d.mask is None for d in dets) and not b.has_masks


def test_box_weights_carry_no_masks(tiny_weights: Path) -> None:
    b = backend(tiny_weights)
    assert b.task == "detect" and not b.has_masks


def test_weights_of_the_other_task_are_refused_by_name(
    tiny_weights: Path, tiny_segment_weights: Path
) -> None:
    with pytest.raises(WeightsError, match=r"segment model, but task detect was asked for") as boxes_wanted:
        backend(tiny_segment_weights, task=Task.DETECT)
    assert tiny_segment_weights.name in str(boxes_wanted.value)
    with pytest.raises(WeightsError, match=r"detect model, but task segment was asked for") as masks_wanted:
        backend(tiny_weights, task=Task.SEGMENT)
    assert tiny_weights.name in str(masks_wanted.value) and "--task segment" in str(masks_wanted.value)
    assert backend(tiny_segment_weights, task=Task.SEGMENT).has_masks


def test_eval_reports_mask_average_precision_for_segmentation_weights(
    tiny_segment_weights: Path, tiny_weights: Path, tmp_path: Path
) -> None:
    data = write_segment_dataset(tmp_path / "seg", n_train=0, n_val=8)
    result = evaluate(tiny_segment_weights, data, 0.25, SIDE_PX, device="cpu")
    chair = result.classes["chair"]
    assert chair.mask_ap50 is not None and chair.ap50 is not None and chair.mask_ap50 > 0.5
    assert result.goal_mean["mask_ap50"] is not None
    boxes_only = evaluate(tiny_weights, data, 0.25, SIDE_PX, device="cpu")
    assert boxes_only.classes["chair"].mask_ap50 is None and boxes_only.goal_mean["mask_ap50"] is None
