"""Labelled frames: boxes from the semantic mask, tiny and heavily truncated boxes dropped."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from objnav.contracts.common import GOAL_CATEGORIES, Camera
from services.sim.core.agent import AgentState
from services.sim.core.dataset import CLASS_NAMES, Box, boxes_from_mask
from services.sim.core.meshes import Part
from services.sim.core.scene import OrientedBox, Scene, SceneObject


def _scene() -> Scene:
    mesh = trimesh.creation.box((0.5, 0.5, 0.5))
    objects = [
        SceneObject(1, "chair", OrientedBox((3.0, 0.0), 0.0, (0.5, 0.5, 0.9)), (Part(mesh, (1, 1, 1)),)),
        SceneObject(2, "bed", OrientedBox((3.0, 0.3), 0.0, (1.4, 2.0, 0.6)), (Part(mesh, (1, 1, 1)),)),
        SceneObject(3, "tv", OrientedBox((3.0, -2.9), 0.0, (1.0, 0.1, 0.6), 1.0), (Part(mesh, (1, 1, 1)),)),
    ]
    return Scene("t", [], objects)


def test_class_names_start_with_the_goal_categories() -> None:
    assert CLASS_NAMES[: len(GOAL_CATEGORIES)] == GOAL_CATEGORIES
    assert len(set(CLASS_NAMES)) == len(CLASS_NAMES) >= 16


def test_boxes_from_mask() -> None:
    camera = Camera()
    semantic = np.zeros((480, 640), np.int32)
    semantic[100:200, 300:360] = 1  # a chair in view
    semantic[10:14, 10:14] = 2  # a few bed pixels: tiny
    semantic[300:480, 0:20] = 3  # a sliver of a tv at the border, its box mostly outside the image
    state = AgentState(0.0, 0.0, 0.0)
    boxes = boxes_from_mask(semantic, _scene(), state, camera)
    assert boxes == [Box(CLASS_NAMES.index("chair"), 1, (300, 100, 360, 200))]
    cx, cy, w, h = (float(v) for v in boxes[0].yolo_line(640, 480).split()[1:])
    assert (cx, cy, w, h) == pytest.approx((330 / 640, 150 / 480, 60 / 640, 100 / 480), abs=1e-6)


def _chair_outline_px(semantic: np.ndarray) -> np.ndarray:
    """The segmentation label of instance 1 (a chair) in ``semantic``, as (N, 2) pixel x y points."""
    state = AgentState(0.0, 0.0, 0.0)
    chair = next(b for b in boxes_from_mask(semantic, _scene(), state, Camera()) if b.instance_id == 1)
    line = chair.yolo_segment_line(semantic)
    assert line is not None
    class_id, *coords = line.split()
    assert int(class_id) == CLASS_NAMES.index("chair")
    return np.array(coords, float).reshape(-1, 2) * [640, 480]


def test_a_segmentation_label_outlines_only_the_visible_pixels_of_the_instance() -> None:
    semantic = np.zeros((480, 640), np.int32)
    semantic[100:200, 300:360] = 1  # the chair
    semantic[150:200, 330:360] = 2  # a bed in front hides its lower right quarter: an L is left
    semantic[190:200, 300:305] = 0
    xy = _chair_outline_px(semantic)
    assert len(xy) >= 6  # an L has six corners, a box four
    assert xy[:, 0].min() == pytest.approx(300.5) and xy[:, 0].max() == pytest.approx(359.5)
    assert xy[:, 1].min() == pytest.approx(100.5) and xy[:, 1].max() == pytest.approx(199.5)
    # the occluded quarter lies outside the outline: its centre is not inside the polygon
    import cv2

    polygon = xy.astype(np.float32).reshape(-1, 1, 2)
    assert cv2.pointPolygonTest(polygon, (345.0, 175.0), False) < 0
    assert cv2.pointPolygonTest(polygon, (315.0, 125.0), False) > 0


def test_a_segmentation_label_outlines_every_part_of_an_instance_seen_in_pieces() -> None:
    import cv2

    semantic = np.zeros((480, 640), np.int32)
    semantic[100:200, 300:360] = 1  # the chair
    semantic[140:160, 280:380] = 2  # a bed's edge across it: back above, seat below
    semantic[150:200, 352:360] = 0  # and a gap beside the seat: a leg apart on the right
    semantic[150:200, 356:358] = 1
    xy = _chair_outline_px(semantic)
    # the polygon spans what the box spans (ultralytics takes a polygon's box as its extent)
    assert xy[:, 0].min() == pytest.approx(300.5) and xy[:, 0].max() == pytest.approx(359.5)
    assert xy[:, 1].min() == pytest.approx(100.5) and xy[:, 1].max() == pytest.approx(199.5)
    # filled as ultralytics fills it for training, it covers the three parts and not the bed between
    filled = np.zeros((480, 640), np.uint8)
    cv2.fillPoly(filled, [np.round(xy - 0.5).astype(np.int32)], 1)
    chair_px, bed_px = semantic == 1, semantic == 2
    assert (filled.astype(bool) & chair_px).sum() >= 0.95 * chair_px.sum()
    assert (filled.astype(bool) & bed_px).sum() <= 0.05 * bed_px[140:160, 300:360].sum()


def test_truncated_but_mostly_inside_box_is_kept() -> None:
    camera = Camera()
    semantic = np.zeros((480, 640), np.int32)
    # the chair straight ahead at 3 m spans the image centre; cut its mask at the left border
    semantic[200:400, 0:350] = 1
    state = AgentState(0.0, 0.0, math.radians(-2.0))
    assert [b.instance_id for b in boxes_from_mask(semantic, _scene(), state, camera)] == [1]


def test_val_fraction_zero_holds_out_no_house() -> None:
    from services.sim.cli import _val_count

    assert _val_count(48, 0.0) == 0  # a folder of validation houses, evaluated whole
    assert _val_count(48, 0.1) == 5
    assert _val_count(3, 0.01) == 1  # a positive share keeps at least one house
    assert _val_count(1, 0.5) == 0


class _FlakyScene:
    """Fails its first ``failures`` renders the way an overrun or dead renderer does."""

    def __init__(self, failures: int, code: str) -> None:
        self.failures, self.code, self.calls = failures, code, 0

    def render(self, state: AgentState) -> str:
        from objnav.errors import ObjnavError

        self.calls += 1
        if self.calls <= self.failures:
            raise ObjnavError(self.code, "rendering a frame took longer than 10 s")
        return f"frame at {state.x_m}"


def test_dataset_render_retries_a_renderer_that_timed_out_or_died() -> None:
    from objnav.contracts.sim import SimError
    from services.sim.cli import RENDER_ATTEMPTS, _render_retrying

    for code in (SimError.RENDER_TIMEOUT, SimError.RENDERER_UNAVAILABLE):
        scene = _FlakyScene(RENDER_ATTEMPTS - 1, code)
        assert _render_retrying(scene, AgentState(1.5, 0.0, 0.0)) == "frame at 1.5"
        assert scene.calls == RENDER_ATTEMPTS


def test_dataset_render_gives_up_after_its_attempts_and_never_retries_other_errors() -> None:
    from objnav.contracts.sim import SimError
    from objnav.errors import ObjnavError
    from services.sim.cli import RENDER_ATTEMPTS, _render_retrying

    always = _FlakyScene(RENDER_ATTEMPTS, SimError.RENDER_TIMEOUT)
    with pytest.raises(ObjnavError) as info:
        _render_retrying(always, AgentState(0.0, 0.0, 0.0))
    assert info.value.code == SimError.RENDER_TIMEOUT and always.calls == RENDER_ATTEMPTS
    other = _FlakyScene(1, "SCENE_NOT_FOUND")
    with pytest.raises(ObjnavError):
        _render_retrying(other, AgentState(0.0, 0.0, 0.0))
    assert other.calls == 1
