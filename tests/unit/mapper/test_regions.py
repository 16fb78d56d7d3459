"""Room segmentation of the explored map, on literal maps: rooms are cut at doorways, not in corridors."""

from __future__ import annotations

import numpy as np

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
