"""Goal localisation: boxes on a depth image land on the right cells; instances nearest first."""

from __future__ import annotations

import math

import numpy as np

from objnav.contracts.common import GROUND_TRUTH_SOURCE, Camera, Detection, Pose
from objnav.geometry import MapGeometry
from objnav.masks import rle_from_bool
from services.mapper.core.config import MapperConfig
from services.mapper.core.objects import (
    LocalisedCells,
    ObjectCells,
    detection_cells,
    forget_instance,
    instances,
    integrate_detections,
)
from tests.unit.mapper.scenes import wall_depth

CAMERA = Camera()
CONFIG = MapperConfig()
GEO = MapGeometry()


def box(category: str, x1: float, y1: float, x2: float, y2: float, confidence: float = 0.95) -> Detection:
    return Detection(category=category, confidence=confidence, box_xyxy_px=(x1, y1, x2, y2), source="test")


def test_box_on_a_wall_two_metres_east_lands_on_column_520() -> None:
    depth = wall_depth(CAMERA, 2.0)
    flat = detection_cells(
        depth, box("tv", 300, 100, 340, 200), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG
    )
    rows, cols = np.divmod(flat, GEO.size_cells)
    assert set(cols.tolist()) == {520}
    assert rows.min() >= 477 and rows.max() <= 483


def test_background_behind_a_box_is_not_the_object() -> None:
    depth = wall_depth(CAMERA, 4.0)
    depth[150:330, 250:390] = 1.5  # an object 1.5 m ahead, in front of a wall at 4 m
    detection = box("chair", 240, 140, 400, 340)  # the box is a little larger than the object
    flat = detection_cells(depth, detection, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    _, cols = np.divmod(flat, GEO.size_cells)
    assert set(cols.tolist()) == {480 + 30}


def test_furniture_in_front_of_the_object_is_not_the_object() -> None:
    """A couch 3 m ahead behind a coffee table at 2.2 m that hides the lower part of its box."""
    depth = wall_depth(CAMERA, 4.0)
    depth[150:330, 250:390] = 3.0  # the couch
    depth[265:330, 250:390] = 2.2  # the table in front of it, over the lower third of the box
    detection = box("couch", 250, 150, 390, 330)
    flat = detection_cells(depth, detection, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    _, cols = np.divmod(flat, GEO.size_cells)
    assert len(flat) and set(cols.tolist()) == {480 + 60}  # at 3.0 m only, none at 2.2 m (col 524)


def test_box_without_depth_adds_nothing_and_says_why() -> None:
    depth = np.zeros((480, 640), np.float32)
    objects: dict[str, ObjectCells] = {}
    added, skipped = integrate_detections(
        objects, depth, [box("bed", 0, 0, 100, 100)], Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, 0, CONFIG
    )
    assert added == {} and len(skipped) == 1 and objects == {}


def test_two_chairs_are_two_instances_nearest_first() -> None:
    objects: dict[str, ObjectCells] = {}
    pose_east = Pose(x_m=0, y_m=0, heading_rad=0)
    pose_west = Pose(x_m=0, y_m=0, heading_rad=math.pi)
    integrate_detections(
        objects,
        wall_depth(CAMERA, 3.0),
        [box("chair", 300, 100, 340, 200, 0.9)],
        pose_east,
        CAMERA,
        0,
        CONFIG,
    )
    integrate_detections(
        objects,
        wall_depth(CAMERA, 1.5),
        [box("chair", 300, 100, 340, 200, 0.8)],
        pose_west,
        CAMERA,
        1,
        CONFIG,
    )
    found = instances("chair", objects["chair"], (0.0, 0.0), GEO)
    assert len(found) == 2
    assert found[0].nearest_cell[1] == 480 - 30 and abs(found[0].distance_m - 1.5) < 0.06
    assert found[1].nearest_cell[1] == 480 + 60 and found[1].frames == [0]
    assert found[0].max_confidence == 0.8
    again = ObjectCells.from_json(objects["chair"].to_json())
    assert again.confidence == objects["chair"].confidence and again.frame == objects["chair"].frame


def test_floor_inside_the_box_in_front_of_a_low_object_is_not_the_object() -> None:
    # A bed-like object whose front face stands 2 m ahead, 0.5 m high, on a floor seen below it.
    depth = np.zeros((480, 640), np.float32)
    rows_px = np.arange(480, dtype=np.float32)[:, None]
    cy = (CAMERA.height_px - 1) / 2.0
    below_horizon = rows_px > cy
    floor_m = np.where(
        below_horizon, CAMERA.sensor_height_m * CAMERA.focal_px / np.maximum(rows_px - cy, 1e-3), 0
    )
    depth[:] = np.where(floor_m < CAMERA.max_depth_m, floor_m, 0).astype(np.float32)
    top_px = int(cy + (CAMERA.sensor_height_m - 0.5) * CAMERA.focal_px / 2.0)
    bottom_px = int(cy + CAMERA.sensor_height_m * CAMERA.focal_px / 2.0)
    depth[top_px:bottom_px, 220:420] = 2.0
    detection = box("bed", 210, top_px - 5, 430, 470)  # the box reaches down onto the floor in front
    flat = detection_cells(depth, detection, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    _, cols = np.divmod(flat, GEO.size_cells)
    assert cols.size and cols.min() >= 480 + 40 - 1  # nothing nearer than the object's face


def test_what_stands_in_the_margin_of_a_box_is_not_the_object() -> None:
    depth = wall_depth(CAMERA, 4.5)
    depth[100:300, 200:440] = 3.0  # the object, 3 m ahead
    depth[100:300, 200:240] = 2.3  # a door jamb nearer, inside the box's left margin
    flat = detection_cells(
        depth, box("bed", 200, 100, 440, 300), Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG
    )
    _, cols = np.divmod(flat, GEO.size_cells)
    assert set(cols.tolist()) == {480 + 60}


def couch_behind_a_table() -> tuple[np.ndarray, np.ndarray, Detection]:
    """A couch 3 m ahead whose lower half a coffee table 2.2 m ahead hides, but for its two arms.

    Returns the depth, the couch's visible pixels (what its instance mask holds) and its box
    (the visible pixels' tight box, as the ground-truth detector gives it)."""
    depth = wall_depth(CAMERA, 4.0)
    couch = np.zeros(depth.shape, bool)
    couch[150:215, 250:390] = True  # the back and seat, above the table
    couch[215:300, 250:270] = couch[215:300, 370:390] = True  # the arms, either side of the table
    depth[couch] = 3.0
    depth[215:330, 270:370] = 2.2  # the table: over the couch's lower half, down to the floor
    return depth, couch, box("couch", 250, 150, 390, 300)


TABLE_COL = 480 + 44  # 2.2 m ahead
COUCH_COL = 480 + 60  # 3.0 m ahead


def test_boxes_put_a_couch_behind_a_coffee_table_on_the_table() -> None:
    """Today's failure, with boxes only: the table fills most of the box's core."""
    depth, _, detection = couch_behind_a_table()
    flat = detection_cells(depth, detection, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    _, cols = np.divmod(flat, GEO.size_cells)
    assert TABLE_COL in set(cols.tolist())
    objects: dict[str, ObjectCells] = {}
    integrate_detections(objects, depth, [detection], Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, 0, CONFIG)
    nearest = instances("couch", objects["couch"], (0.0, 0.0), GEO)[0]
    assert nearest.nearest_cell[1] == TABLE_COL  # the agent would be sent to the table


def test_a_mask_puts_the_couch_behind_the_coffee_table_on_the_couch() -> None:
    depth, couch, detection = couch_behind_a_table()
    masked = detection.model_copy(update={"mask": rle_from_bool(couch)})
    flat = detection_cells(depth, masked, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    rows, cols = np.divmod(flat, GEO.size_cells)
    assert len(flat) and set(cols.tolist()) == {COUCH_COL}  # on the couch, none on the table
    objects: dict[str, ObjectCells] = {}
    integrate_detections(objects, depth, [masked], Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, 0, CONFIG)
    found = instances("couch", objects["couch"], (0.0, 0.0), GEO)
    assert len(found) == 1 and found[0].nearest_cell[1] == COUCH_COL
    # the couch is 140 px wide at 3 m: about 1.1 m, i.e. 21-22 cells across
    assert 20 <= rows.max() - rows.min() + 1 <= 23


def test_a_predicted_mask_that_spills_onto_the_coffee_table_still_lands_on_the_couch() -> None:
    """A segmentation model's couch mask with a blob on the table in front (seen in procgen:100005):
    the blob's pixels are nearer than the couch's by more than ``object_depth_near_m``."""
    depth, couch, detection = couch_behind_a_table()
    spilled = couch.copy()
    spilled[240:300, 290:340] = True  # part of the table's top, inside the mask
    predicted = detection.model_copy(update={"mask": rle_from_bool(spilled), "source": "yolov8n-seg"})
    flat = detection_cells(depth, predicted, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    _, cols = np.divmod(flat, GEO.size_cells)
    assert len(flat) and set(cols.tolist()) == {COUCH_COL}
    # the ground-truth detector's masks are exact, so the same pixels from it are all projected
    exact = predicted.model_copy(update={"source": GROUND_TRUTH_SOURCE})
    flat = detection_cells(depth, exact, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    assert TABLE_COL in set(np.divmod(flat, GEO.size_cells)[1].tolist())


def test_a_predicted_mask_blob_on_furniture_just_in_front_is_not_the_object() -> None:
    """A blob on a low table only 0.25 m in front of the couch (within the occluder band): its
    cells are apart from the couch's, and fewer pixels land on them, so they are dropped."""
    depth = wall_depth(CAMERA, 4.0)
    depth[150:300, 250:390] = 3.0  # the couch
    depth[300:330, 250:390] = 2.75  # a low table just in front of it
    mask = np.zeros(depth.shape, bool)
    mask[150:300, 250:390] = True
    mask[305:325, 300:340] = True  # the spill: a blob on the table, apart from the couch's pixels
    predicted = box("couch", 250, 150, 390, 325).model_copy(
        update={"mask": rle_from_bool(mask), "source": "yolov8n-seg"}
    )
    flat = detection_cells(depth, predicted, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    assert len(flat) and set(np.divmod(flat, GEO.size_cells)[1].tolist()) == {COUCH_COL}


def test_a_predicted_mask_that_spills_onto_the_floor_and_wall_lands_on_the_object() -> None:
    depth = wall_depth(CAMERA, 4.0)
    rows_px = np.arange(480, dtype=np.float32)[:, None]
    cy = (CAMERA.height_px - 1) / 2.0
    floor_m = CAMERA.sensor_height_m * CAMERA.focal_px / np.maximum(rows_px - cy, 1e-3)
    depth[:] = np.where((rows_px > cy) & (floor_m < 4.0), floor_m, depth).astype(np.float32)
    depth[150:330, 280:360] = 2.0  # an object 2 m ahead, in front of the wall, above the floor
    mask = np.zeros(depth.shape, bool)
    mask[140:400, 270:370] = True  # ten pixels too wide each side, down onto the floor in front
    predicted = box("chair", 270, 140, 370, 400).model_copy(
        update={"mask": rle_from_bool(mask), "source": "yolov8n-seg"}
    )
    flat = detection_cells(depth, predicted, Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, CONFIG)
    _, cols = np.divmod(flat, GEO.size_cells)
    assert len(flat) and set(cols.tolist()) == {480 + 40}  # neither floor nor wall


def test_mask_pixels_without_depth_add_nothing_and_say_so() -> None:
    depth, couch, detection = couch_behind_a_table()
    depth[couch] = 0.0  # too near for the sensor
    masked = detection.model_copy(update={"mask": rle_from_bool(couch)})
    objects: dict[str, ObjectCells] = {}
    added, skipped = integrate_detections(
        objects, depth, [masked], Pose(x_m=0, y_m=0, heading_rad=0), CAMERA, 0, CONFIG
    )
    assert added == {} and skipped == ["detection 0 (couch): no depth reading under its mask"]


def test_localised_detections_say_where_and_how_far_by_depth() -> None:
    depth, couch, detection = couch_behind_a_table()
    masked = detection.model_copy(update={"mask": rle_from_bool(couch)})
    depth[0:40, 0:40] = 0.0  # no reading under the bed's box
    landed: list[LocalisedCells] = []
    integrate_detections(
        {},
        depth,
        [box("bed", 0, 0, 40, 40), masked],
        Pose(x_m=0, y_m=0, heading_rad=0),
        CAMERA,
        0,
        CONFIG,
        landed,
    )
    assert [(item.index, item.category) for item in landed] == [(1, "couch")]  # the bed box has no pixel
    assert abs(landed[0].nearest_range_m - 3.0) <= 0.05 and abs(landed[0].centroid_xy_m[0] - 3.0) <= 0.05


def test_forgetting_an_instance_removes_its_cells_only() -> None:
    seen = ObjectCells()
    size = GEO.size_cells
    near = [480 * size + 500, 480 * size + 501, 481 * size + 501]  # one group
    far = [480 * size + 560]  # another, 3 m further
    seen.add(np.array(near + far, np.int64), 0.9, 0)
    assert forget_instance(seen, (480, 700), GEO) == 0  # no instance there: nothing removed
    assert forget_instance(seen, (481, 501), GEO) == 3
    assert set(seen.confidence) == set(far) == set(seen.frame)
    left = instances("chair", seen, (0.0, 0.0), GEO)
    assert [i.nearest_cell for i in left] == [(480, 560)]
