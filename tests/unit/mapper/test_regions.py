"""Room segmentation of the explored map, on literal maps: rooms are cut at doorways, not in corridors."""

from __future__ import annotations

import math

import numpy as np

from objnav.contracts.common import Camera, Pose
from objnav.layout_map import LayoutMap
from services.mapper.core.config import MapperConfig
from services.mapper.core.context import cast_rays
from services.mapper.core.episode import ContextQuery, ObservationRecord, frontiers_response
from services.mapper.core.objects import ObjectCells
from services.mapper.core.regions import region_near, segment_regions

CELL_M = 0.05


def two_rooms(door_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Two 3 m x 3 m rooms side by side, one wall between them with a door ``door_cells`` wide."""
    explored = np.zeros((80, 150), bool)
    obstacle = np.zeros_like(explored)
    explored[10:70, 10:140] = True
    obstacle[9:71, 9] = obstacle[9:71, 140] = True
    obstacle[9, 9:141] = obstacle[70, 9:141] = True
    obstacle[10:70, 74:76] = True  # the partition
    door_top = 40 - door_cells // 2
    obstacle[door_top : door_top + door_cells, 74:76] = False
    return explored, obstacle


def test_a_doorway_separates_two_rooms() -> None:
    explored, obstacle = two_rooms(door_cells=16)  # 0.8 m door
    regions = segment_regions(explored, obstacle, CELL_M)
    west, east = regions.labels[40, 40], regions.labels[40, 110]
    assert west > 0 and east > 0 and west != east
    assert len(regions.areas_m2) == 2
    assert abs(regions.areas_m2[int(west)] - 64 * 60 * CELL_M**2) < 0.5  # about 3.2 m x 3 m


def test_an_opening_wider_than_a_door_is_one_room() -> None:
    explored, obstacle = two_rooms(door_cells=40)  # 2 m opening: one open-plan room
    regions = segment_regions(explored, obstacle, CELL_M)
    assert regions.labels[40, 40] == regions.labels[40, 110] > 0


def test_unexplored_and_obstacle_cells_have_no_region_but_objects_take_the_room_beside_them() -> None:
    explored, obstacle = two_rooms(door_cells=16)
    obstacle[30:36, 120:126] = True  # a bed in the east room
    explored[:, :5] = False
    regions = segment_regions(explored, obstacle, CELL_M)
    assert regions.labels[0, 0] == 0 and regions.labels[32, 122] == 0
    assert regions.object_labels[32, 122] == regions.labels[40, 110]


def test_a_frontier_opens_from_the_room_it_borders() -> None:
    explored, obstacle = two_rooms(door_cells=16)
    regions = segment_regions(explored, obstacle, CELL_M)
    rows = np.arange(20, 30)
    cols = np.full(10, 139)  # along the east room's far wall
    assert region_near(regions.labels, rows, cols) == regions.labels[40, 110]
    assert region_near(regions.labels, np.array([], int), np.array([], int)) is None


def test_an_empty_map_has_no_region() -> None:
    empty = np.zeros((20, 20), bool)
    regions = segment_regions(empty, empty, CELL_M)
    assert not regions.labels.any() and regions.areas_m2 == {}


def test_frontiers_with_context_name_their_room_its_objects_and_the_views_that_cover_them() -> None:
    config = MapperConfig()
    geo = config.geometry
    layout = LayoutMap.empty()
    layout.explored[440:521, 420:541] = True
    for r0, r1, c0, c1 in [
        (440, 441, 420, 541),
        (520, 521, 420, 541),
        (440, 521, 420, 421),
        (440, 521, 540, 541),
    ]:
        layout.obstacle[r0:r1, c0:c1] = True
    layout.obstacle[440:521, 479:481] = True  # the partition
    layout.obstacle[472:488, 479:481] = False  # its 0.8 m door
    layout.obstacle[440, 440:461] = False  # the west room opens north
    layout.obstacle[470:491, 540] = False  # the east room opens east
    camera = Camera()
    records = []
    for index, heading in enumerate([math.pi / 2, 0.0, math.pi / 2]):
        x_m, y_m = geo.xy_of(470, 450)
        rays = cast_rays(layout.obstacle, geo, x_m, y_m, heading, math.radians(camera.hfov_deg), config)
        pose = Pose(x_m=x_m, y_m=y_m, heading_rad=heading)
        records.append(ObservationRecord(index, f"objnav:frame:f{index}", pose, camera, False, False, rays))
    layout.meta["pose"] = records[-1].pose.model_dump()
    bed, sink = ObjectCells(), ObjectCells()
    bed.add(np.array([r * geo.size_cells + c for r in range(500, 506) for c in range(520, 528)]), 0.9, 0)
    sink.add(np.array([r * geo.size_cells + c for r in range(445, 448) for c in range(421, 424)]), 0.8, 1)
    query = ContextQuery({"bed": bed, "sink": sink}, goal="bed")

    plain = frontiers_response("e", 1, layout, records, config)
    assert plain.regions == [] and all(f.region_id is None and f.views == [] for f in plain.frontiers)
    response = frontiers_response("e", 1, layout, records, config, query)
    by_col = {f.cell[1] >= 500: f for f in response.frontiers}
    north, east = by_col[False], by_col[True]
    assert north.region_id is not None and east.region_id is not None and north.region_id != east.region_id
    regions = {r.id: r for r in response.regions}
    assert regions[north.region_id].objects == ["sink"] and not regions[north.region_id].goal_seen
    assert regions[east.region_id].objects == ["bed"] and regions[east.region_id].goal_seen
    assert regions[north.region_id].observations == 3 and regions[east.region_id].observations == 0
    # the north-facing views cover the north opening, the east-facing one does not
    assert {v.frame_key for v in north.views} >= {"objnav:frame:f0", "objnav:frame:f2"}
    assert all(0 < v.weight <= 1 for v in north.views)
    assert north.views == sorted(north.views, key=lambda v: -v.weight)
