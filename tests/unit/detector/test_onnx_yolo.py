"""YOLO on onnxruntime alone: same detections as ultralytics on the same export, and no torch.

On the shipped weights and frames the simulator renders here (the tiny test weights take minutes
to train on a loaded machine).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from objnav.files import file_sha256
from services.detector.core.onnx_yolo import OnnxYolo, letterbox, nms
from services.detector.core.runtime import cached_onnx
from services.detector.settings import DetectorSettings

SIZE_PX = 320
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


@pytest.fixture(scope="module")
def frames() -> list[np.ndarray]:
    """RGB frames (480, 640, 3) of a validation house, rendered by the simulator's core."""
    from services.sim.core.agent import AgentState
    from services.sim.settings import SimSettings
    from services.sim.world import World

    world = World(SimSettings(isolate_renderer="always"))
    try:
        loaded = world.scene("procgen:100000")
        images = []
        for room in loaded.scene.rooms[:3]:
            x_m, y_m = np.asarray(room.polygon_xy, float).mean(axis=0)
            for yaw_rad in (0.0, 1.6, 3.2):
                images.append(loaded.render(AgentState(float(x_m), float(y_m), yaw_rad, 0.0)).rgb)
        return images
    finally:
        world.close()


@pytest.fixture(scope="module")
def shipped_onnx(tmp_path_factory: pytest.TempPathFactory) -> Path:
    weights = DetectorSettings().weights
    return cached_onnx(weights, file_sha256(weights), SIZE_PX, tmp_path_factory.mktemp("onnx"))


@pytest.mark.slow
def test_onnxruntime_alone_matches_ultralytics_on_the_same_export(
    shipped_onnx: Path, frames: list[np.ndarray]
) -> None:
    from services.detector.core.yolo import import_ultralytics

    ours = OnnxYolo(shipped_onnx)
    assert "bed" in ours.names.values() and ours.stride_px == 32
    theirs = import_ultralytics().YOLO(str(shipped_onnx), task="detect")
    found = 0
    for image in frames:
        (mine,) = ours.predict([image], SIZE_PX, 0.25, 0.7)
        (result,) = theirs.predict(
            [np.ascontiguousarray(image[:, :, ::-1])],
            imgsz=SIZE_PX,
            conf=0.25,
            iou=0.7,
            device="cpu",
            verbose=False,
        )
        assert mine.class_id.tolist() == result.boxes.cls.numpy().astype(int).tolist()
        np.testing.assert_allclose(mine.confidence, result.boxes.conf.numpy(), atol=1e-4)
        np.testing.assert_allclose(mine.xyxy_px, result.boxes.xyxy.numpy(), atol=0.05)
        found += len(mine.class_id)
    assert found >= 5  # the comparison compared boxes, not empty lists
    batched = ours.predict(frames, SIZE_PX, 0.25, 0.7)  # frames of one shape run as one batch
    for image, boxes in zip(frames, batched, strict=True):
        (alone,) = ours.predict([image], SIZE_PX, 0.25, 0.7)
        np.testing.assert_allclose(boxes.xyxy_px, alone.xyxy_px, atol=1e-2)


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
images = np.load(sys.argv[4])
detections = backend.detect_batch([FrameData(rgb=image) for image in images])
print(json.dumps({"runtime": str(backend.runtime), "detections": sum(len(d) for d in detections),
                  "torch": "torch" in sys.modules, "ultralytics": "ultralytics" in sys.modules}))
"""


@pytest.mark.slow
def test_the_onnx_path_never_imports_torch(frames: list[np.ndarray], tmp_path: Path) -> None:
    """The service's default configuration (the shipped .pt weights, runtime auto, on CPU): the first
    load exports in a child process, and neither that load nor a later one brings torch or
    ultralytics into the process."""
    images_path = tmp_path / "frames.npy"
    np.save(images_path, np.stack(frames))
    cache = tmp_path / "cache"
    weights = DetectorSettings().weights
    for attempt in ("exports", "reuses the export"):
        done = subprocess.run(
            [sys.executable, "-c", _CHILD, str(weights), str(cache), str(SIZE_PX), str(images_path)],
            cwd=PROJECT_ROOT,
            capture_output=True,
            text=True,
            timeout=900,
            check=False,
        )
        assert done.returncode == 0, done.stderr[-2000:]
        report = json.loads(done.stdout.strip().splitlines()[-1])
        assert report["runtime"] == "onnx", attempt
        assert report["detections"] >= 5, attempt
        assert not report["torch"] and not report["ultralytics"], (attempt, report)
        assert len(list(cache.glob("*.onnx"))) == 1


def test_the_sessions_threads_do_not_busy_wait_unless_asked(shipped_onnx: Path) -> None:
    """By default the detector's threads sleep between frames (the sim's renderer and the mapper
    need the cores); OBJNAV_DETECTOR_ONNX_SPINNING=true restores onnxruntime's busy-waiting."""
    quiet = OnnxYolo(shipped_onnx).session.get_session_options()
    assert quiet.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    spinning = OnnxYolo(shipped_onnx, spinning=True).session.get_session_options()
    assert spinning.get_session_config_entry("session.intra_op.allow_spinning") == "1"
    assert DetectorSettings().onnx_spinning is False
