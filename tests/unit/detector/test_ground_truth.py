from __future__ import annotations

import numpy as np
import pytest

from objnav.contracts.detector import DetectorError
from objnav.errors import ObjnavError
from services.detector.core.backend import FrameData
from services.detector.core.ground_truth import GroundTruthBackend, instance_boxes
from services.detector.core.vocabulary import build_aliases

SEMANTIC = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [0, 7, 7, 0, 0, 0],
        [0, 7, 7, 0, 3, 0],
        [0, 0, 0, 0, 3, 3],
        [9, 0, 0, 0, 0, 0],
    ],
    np.int32,
)


def test_boxes_are_tight_with_exclusive_far_edges() -> None:
    boxes = instance_boxes(SEMANTIC, [7, 3, 9])
    assert boxes == {7: (1.0, 1.0, 3.0, 3.0), 3: (4.0, 2.0, 6.0, 4.0), 9: (0.0, 4.0, 1.0, 5.0)}


def test_instances_not_in_view_or_too_small_are_left_out() -> None:
    assert instance_boxes(SEMANTIC, [42]) == {}
    assert set(instance_boxes(SEMANTIC, [7, 3, 9], min_pixels=3)) == {7, 3}


def test_backend_reports_visible_known_instances_with_categories_and_full_confidence() -> None:
    meta = {"instance_categories": {"7": "sofa", "3": "chair", "12": "bed", "0": "wall"}}
    backend = GroundTruthBackend(build_aliases())
    detections = backend.detect(FrameData(semantic=SEMANTIC, meta=meta))
    assert [(d.instance_id, d.category) for d in detections] == [(3, "chair"), (7, "couch")]
    assert all(d.confidence == 1.0 and d.source == "ground-truth" for d in detections)
    assert detections[1].box_xyxy_px == (1.0, 1.0, 3.0, 3.0)


def test_pixels_of_instances_without_a_category_are_not_objects() -> None:
    backend = GroundTruthBackend(build_aliases())
    assert backend.detect(FrameData(semantic=SEMANTIC, meta={"instance_categories": {}})) == []


@pytest.mark.parametrize(
    ("frame", "why"),
    [
        (FrameData(semantic=SEMANTIC, meta={}), "instance_categories"),
        (FrameData(semantic=SEMANTIC, meta={"instance_categories": {"x": "bed"}}), "non-integer"),
        (FrameData(rgb=np.zeros((5, 6, 3), np.uint8)), "semantic"),
    ],
)
def test_frames_without_ground_truth_give_a_typed_error(frame: FrameData, why: str) -> None:
    with pytest.raises(ObjnavError) as info:
        GroundTruthBackend(build_aliases()).detect(frame)
    assert info.value.code == DetectorError.GROUND_TRUTH_UNAVAILABLE
    assert why in info.value.message
