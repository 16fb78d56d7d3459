"""YOLO on onnxruntime alone: same detections as ultralytics on the same export, and no torch."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.detector.core.onnx_yolo import OnnxYolo, letterbox, nms
from services.detector.training import export_onnx
from tests.unit.detector.synthetic import SIDE_PX, draw

HELD_OUT = 5000
PROJECT_ROOT = Path(__file__).resolve().parents[3]


def test_letterbox_keeps_the_aspect_and_pads_to_the_stride() -> None:
    boxed = letterbox(np.zeros((480, 640, 3), np.uint8), 320, 32)
    assert boxed.image.shape == (256, 320, 3)  # 240 rows padded to the next multiple of 32
    assert boxed.pad_xy_px == (0, 8) and boxed.gain_xy == (0.5, 0.5)
    assert (boxed.image[:8] == 114).all() and (boxed.image[8:248] == 0).all()


def test_nms_keeps_the_best_of_overlapping_boxes() -> None:
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30]], np.float32)
    scores = np.array([0.8, 0.9, 0.5], np.float32)
    assert nms(boxes, scores, 0.5).tolist() == [1, 2]
    assert nms(boxes, scores, 0.9).tolist() == [1, 0, 2]  # IoU 0.68 is under 0.9: both stay


def _images() -> list[np.ndarray]:
    square = [draw(i, HELD_OUT)[0] for i in range(4)]
    band = np.full((SIDE_PX, SIDE_PX // 2, 3), 128, np.uint8)
    wide = [np.concatenate([img, band], axis=1) for img in square]
    return square + wide[:2]


@pytest.mark.slow
def test_onnxruntime_alone_matches_ultralytics_on_the_same_export(tiny_weights: Path, tmp_path: Path) -> None:
    from services.detector.core.yolo import import_ultralytics

    onnx = export_onnx(tiny_weights, tmp_path / "tiny.onnx", SIDE_PX)
    ours = OnnxYolo(onnx)
    assert ours.names == {0: "chair", 1: "sofa"}
    images = _images()
    theirs = import_ultralytics().YOLO(str(onnx), task="detect")
    found = 0
    for image in images:  # one at a time: ultralytics letterboxes a batch of mixed shapes squarely
        (mine,) = ours.predict([image], SIDE_PX, 0.25, 0.7)
        (result,) = theirs.predict(
            [np.ascontiguousarray(image[:, :, ::-1])], imgsz=SIDE_PX, conf=0.25, iou=0.7, device="cpu",
            verbose=False,
        )
        assert mine.class_id.tolist() == result.boxes.cls.numpy().astype(int).tolist()
        np.testing.assert_allclose(mine.confidence, result.boxes.conf.numpy(), atol=1e-4)
        np.testing.assert_allclose(mine.xyxy_px, result.boxes.xyxy.numpy(), atol=0.05)
        found += len(mine.class_id)
    assert found >= 4  # the comparison compared boxes, not empty lists
    batched = ours.predict(images, SIDE_PX, 0.25, 0.7)  # same-shape images run as one batch
    for image, boxes in zip(images, batched, strict=True):
        (alone,) = ours.predict([image], SIDE_PX, 0.25, 0.7)
        np.testing.assert_allclose(boxes.xyxy_px, alone.xyxy_px, atol=1e-3)


_CHILD = """
import json, sys
from pathlib import Path
import numpy as np
from services.detector.core.backend import FrameData
from services.detector.core.runtime import Runtime
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
weights, cache, size = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
backend = YoloBackend(weights, build_aliases(), 0.25, size, device="auto", runtime=Runtime.AUTO,
                      onnx_cache_dir=cache)
backend.load()
image = np.load(sys.argv[4])
detections = backend.detect_batch([FrameData(rgb=image)])[0]
print(json.dumps({"runtime": str(backend.runtime), "detections": len(detections),
                  "torch": "torch" in sys.modules, "ultralytics": "ultralytics" in sys.modules}))
"""


@pytest.mark.slow
def test_the_onnx_path_never_imports_torch(tiny_weights: Path, tmp_path: Path) -> None:
    """The default CPU configuration (.pt weights, runtime auto): the first load exports in a child
    process, and neither that load nor a later one brings torch or ultralytics into the process."""
    image_path = tmp_path / "frame.npy"
    np.save(image_path, draw(0, HELD_OUT)[0])
    cache = tmp_path / "cache"
    for attempt in ("exports", "reuses the export"):
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, str(tiny_weights), str(cache), str(SIDE_PX), str(image_path)],
            cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=600, check=False,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        report = json.loads(done.stdout.strip().splitlines()[-1])
        assert report["runtime"] == "onnx", attempt
        assert report["detections"] >= 1, attempt
        assert not report["torch"] and not report["ultralytics"], (attempt, report)
        assert len(list(cache.glob("*.onnx"))) == 1
