from __future__ import annotations

import numpy as np

from services.detector.evaluation import iou_matrix, match_counts


def boxes(*rows: tuple[float, float, float, float]) -> np.ndarray:
    return np.array(rows, float).reshape(-1, 4)


def test_iou_of_identical_disjoint_and_half_overlapping_boxes() -> None:
    a = boxes((0, 0, 10, 10))
    b = boxes((0, 0, 10, 10), (20, 20, 30, 30), (5, 0, 15, 10))
    np.testing.assert_allclose(iou_matrix(a, b), [[1.0, 0.0, 1 / 3]])


def test_one_detection_counts_for_one_object_only() -> None:
    gt = boxes((0, 0, 40, 40), (100, 0, 140, 40))
    det = boxes((1, 1, 40, 40), (0, 0, 41, 41))
    tp, n_gt, n_det = match_counts(gt, det, np.array([0.9, 0.8]))
    assert (tp, n_gt, n_det) == (1, 2, 2)  # the duplicate is a false positive


def test_small_objects_and_detections_of_them_are_ignored() -> None:
    gt = boxes((0, 0, 40, 40), (100, 100, 110, 110))  # second is 10 x 10 px
    det = boxes((0, 0, 40, 40), (100, 100, 110, 110), (200, 200, 205, 205))
    tp, n_gt, n_det = match_counts(gt, det, np.array([0.9, 0.9, 0.9]))
    assert (tp, n_gt, n_det) == (1, 1, 1)


def test_a_big_false_positive_lowers_precision() -> None:
    tp, n_gt, n_det = match_counts(boxes(), boxes((0, 0, 50, 50)), np.array([0.7]))
    assert (tp, n_gt, n_det) == (0, 0, 1)
