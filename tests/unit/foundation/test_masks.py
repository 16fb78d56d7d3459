"""Instance masks as row-major RLE: literal examples, round trips, and what does not fit a frame."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from objnav.contracts.common import Detection
from objnav.contracts.masks import MaskRLE
from objnav.masks import MaskProblem, bool_of, mask_indices, mask_problem, rle_from_bool, rle_from_indices


def test_the_documented_example() -> None:
    mask = np.array([[0, 0, 1], [1, 0, 0]], bool)
    rle = rle_from_bool(mask)
    assert rle.size_hw_px == (2, 3) and rle.counts == [2, 2, 2]  # row-major: (0,2) and (1,0) touch
    assert mask_indices(rle).tolist() == [2, 3]


def test_a_mask_starting_or_ending_with_foreground_has_zero_end_counts() -> None:
    rle = rle_from_bool(np.array([[1, 1], [0, 1]], bool))
    assert rle.counts == [0, 2, 1, 1, 0]
    assert rle_from_bool(np.ones((2, 2), bool)).counts == [0, 4, 0]
    assert mask_indices(MaskRLE(size_hw_px=(2, 2), counts=[0, 2, 1, 1])).tolist() == [0, 1, 3]


@pytest.mark.parametrize("seed", range(20))
def test_round_trip_of_random_masks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    height, width = (int(v) for v in rng.integers(1, 40, 2))
    mask = rng.random((height, width)) < rng.random()
    rle = rle_from_bool(mask)
    assert sum(rle.counts) == height * width
    assert np.array_equal(bool_of(rle), mask)
    assert np.array_equal(rle_from_indices(np.flatnonzero(mask), height, width).counts, rle.counts)


def test_problems_named() -> None:
    good = rle_from_bool(np.eye(4, dtype=bool))
    assert mask_problem(good, 4, 4) is None
    assert mask_problem(good, 4, 5)[0] == MaskProblem.SIZE_MISMATCH  # type: ignore[index]
    short = MaskRLE(size_hw_px=(4, 4), counts=[0, 1, 5])
    assert mask_problem(short, 4, 4)[0] == MaskProblem.COUNTS_MISMATCH  # type: ignore[index]
    empty = MaskRLE(size_hw_px=(4, 4), counts=[16])
    assert mask_problem(empty, 4, 4)[0] == MaskProblem.EMPTY  # type: ignore[index]
    zero_runs = MaskRLE(size_hw_px=(4, 4), counts=[3, 0, 13])
    assert mask_problem(zero_runs, 4, 4)[0] == MaskProblem.EMPTY  # type: ignore[index]


def test_the_contract_refuses_malformed_masks_and_keeps_boxes_optional() -> None:
    with pytest.raises(ValidationError):
        MaskRLE(size_hw_px=(4, 4), counts=[-1, 17])
    with pytest.raises(ValidationError):
        MaskRLE(size_hw_px=(0, 4), counts=[0])
    with pytest.raises(ValidationError):
        MaskRLE(size_hw_px=(4, 4), counts=[])
    box = {"category": "bed", "confidence": 0.5, "box_xyxy_px": [0, 0, 2, 2], "source": "x"}
    old = Detection.model_validate(box)
    assert old.mask is None
