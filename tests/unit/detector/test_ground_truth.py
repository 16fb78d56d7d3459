from __future__ import annotations

import numpy as np
import pytest

from objnav.contracts.detector import DetectorError
from objnav.errors import ObjnavError
from objnav.masks import bool_of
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


def test_masks_are_the_visible_pixels_of_each_instance() -> None:
    """Instance 7 partly hidden by 5 (a table in front): its mask holds only what is seen."""
    semantic = SEMANTIC.copy()
    semantic[2, 1:3] = 5  # the front object covers 7's lower row
    meta = {"instance_categories": {"7": "couch", "5": "table", "3": "chair"}}
    detections = GroundTruthBackend(build_aliases()).detect(FrameData(semantic=semantic, meta=meta))
    by_id = {d.instance_id: d for d in detections}
    assert by_id[7].mask is not None and by_id[7].mask.size_hw_px == (5, 6)
    assert np.array_equal(bool_of(by_id[7].mask), semantic == 7)
    assert by_id[7].mask.counts == [7, 2, 21]  # row 1, columns 1-2 only
    assert np.array_equal(bool_of(by_id[5].mask), semantic == 5)  # type: ignore[arg-type]
    assert by_id[7].box_xyxy_px == (1.0, 1.0, 3.0, 2.0)


def test_masks_switched_off_give_boxes_only_and_their_own_cache_entries() -> None:
    meta = {"instance_categories": {"7": "couch", "3": "chair"}}
    with_masks = GroundTruthBackend(build_aliases())
    boxes_only = GroundTruthBackend(build_aliases(), masks=False)
    a = with_masks.detect(FrameData(semantic=SEMANTIC, meta=meta))
    b = boxes_only.detect(FrameData(semantic=SEMANTIC, meta=meta))
    assert all(d.mask is None for d in b) and all(d.mask is not None for d in a)
    assert [d.model_copy(update={"mask": None}) for d in a] == b
    assert boxes_only.cache_id == "ground-truth:min_px=1" != with_masks.cache_id
