"""The weights shipped in services/detector/weights load offline and speak objnav's vocabulary.

(Their quality is measured by `objnav detector eval`, recorded in weights/PROVENANCE.md,
not asserted here.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.common import GOAL_CATEGORIES
from services.detector.core.backend import FrameData
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
from services.detector.settings import DEFAULT_IMAGE_SIZE_PX, DEFAULT_WEIGHTS, WEIGHTS_DIR

pytestmark = pytest.mark.slow
SHIPPED = sorted(WEIGHTS_DIR.glob("*.pt")) + sorted(WEIGHTS_DIR.glob("*.onnx"))


def test_the_default_weights_are_shipped_with_their_provenance() -> None:
    assert DEFAULT_WEIGHTS.is_file(), f"{DEFAULT_WEIGHTS} missing"
    assert (WEIGHTS_DIR / "PROVENANCE.md").is_file()
    assert DEFAULT_WEIGHTS.stat().st_size < 16 * 1024 * 1024


@pytest.mark.parametrize("weights", SHIPPED, ids=lambda p: p.name)
def test_shipped_weights_load_and_name_every_goal_category(weights: Path) -> None:
    backend = YoloBackend(weights, build_aliases(), 0.5, DEFAULT_IMAGE_SIZE_PX, device="cpu")
    backend.load()
    assert set(GOAL_CATEGORIES) <= set(backend.class_map().values())
    detections = backend.detect_batch([FrameData(rgb=np.full((480, 640, 3), 128, np.uint8))])[0]
    assert all(d.source == weights.stem for d in detections)
