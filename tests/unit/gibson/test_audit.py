"""The visibility audit on literal Gibson maps: an object against a wall is seen from its success
region, a partition between two rooms hides what stands behind it (no leak), and an object rendered
past its goal channel is reported with how far."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.common import Camera
from objnav.contracts.gibson import SEMEXP_CATEGORIES
from services.sim.audit import OVERHANG_REPORT_M, VISIBLE_FRACTION, audit_scene, grids_of, overhang_m
from services.sim.core.assets import export_assets
from services.sim.core.render_worker import IsolatedRenderer
from services.sim.gibson.build import build_scene, padded_grids
from services.sim.gibson.housemap import HouseMap
from services.sim.gibson.protocol import GibsonTask
from services.sim.world import probe_backend

CH = {name: i for i, name in enumerate(SEMEXP_CATEGORIES)}
H, W = 60, 100


@pytest.fixture(scope="module")
def audit_house(tmp_path_factory: pytest.TempPathFactory) -> Iterator[object]:
    backend = probe_backend("auto")
    opened: list[IsolatedRenderer] = []

    def run(house: HouseMap, open_cols: slice | None = None) -> object:
        grids = padded_grids(house)
        if open_cols is not None:  # take the walls out of these columns of the house map
            pad = (grids.walls.shape[1] - W) // 2
            grids.walls[:, open_cols.start + pad : open_cols.stop + pad] = False
            grids.partitions[:, open_cols.start + pad : open_cols.stop + pad] = False
        scene = build_scene(house, grids)
        scene.task = GibsonTask(grids)
        camera = Camera()
        assets = export_assets(scene, Path(tmp_path_factory.mktemp(house.house)))
        renderer = IsolatedRenderer(assets, camera, backend, timeout_s=60.0)
        opened.append(renderer)
        audit_grids = grids_of(scene, scene.task.navgrid)
        return audit_scene(house.house, scene.objects, audit_grids, renderer.render, camera)

    yield run
    for renderer in opened:
        renderer.close()


def test_an_object_against_a_wall_is_visible_from_its_success_region(audit_house: object) -> None:
    nav = np.zeros((H, W), bool)
    nav[10:50, 10:60] = True  # one 2 x 2.5 m room
    objects = np.zeros((15, H, W), bool)
    objects[CH["toilet"], 26:34, 60:68] = True  # against the room's end, 0.4 m deep
    house = HouseMap("AgainstWall", 0, 0.0, (100, -200), nav & ~objects.any(axis=0), objects)
    result = audit_house(house)  # type: ignore[operator]
    (toilet,) = [i for i in result.instances if i.category == "toilet"]
    assert toilet.stand_cells > 0 and toilet.views > 0
    assert toilet.best_fraction >= VISIBLE_FRACTION
    assert result.never_visible == []


def _two_rooms() -> HouseMap:
    nav = np.zeros((H, W), bool)
    nav[10:50, 5:45] = True  # room A
    nav[10:50, 53:95] = True  # room B, behind a partition 8 cells (0.4 m) thick ...
    nav[44:50, 45:53] = True  # ... with a doorway at its far end
    objects = np.zeros((15, H, W), bool)
    objects[CH["bed"], 14:30, 55:70] = True  # in room B, near the partition
    return HouseMap("Partition", 0, 0.0, (100, -200), nav & ~objects.any(axis=0), objects)


def test_a_partition_hides_the_room_behind_it(audit_house: object) -> None:
    result = audit_house(_two_rooms())  # type: ignore[operator]
    (bed,) = [i for i in result.instances if i.category == "bed"]
    assert bed.best_fraction >= VISIBLE_FRACTION  # from room B
    # its success region reaches into room A (1 m), and from there the partition hides it
    assert result.frames >= 4 and result.leak_frames == 0
    assert math.isfinite(bed.x_m)


def test_a_partition_without_its_wall_is_reported_as_a_leak(audit_house: object) -> None:
    result = audit_house(_two_rooms(), open_cols=slice(44, 54))  # type: ignore[operator]
    assert result.leak_frames >= 1


def test_an_object_rendered_past_its_goal_channel_is_reported_with_its_overhang() -> None:
    # an L of chair cells: its minimum-area rectangle covers the L's empty corner, which the goal
    # channel (and so Gibson's success region) does not hold; a square toilet's box is its cells
    nav = np.zeros((H, W), bool)
    nav[5:55, 5:95] = True
    objects = np.zeros((15, H, W), bool)
    objects[CH["chair"], 20:36, 20:24] = True
    objects[CH["chair"], 32:36, 20:36] = True
    objects[CH["toilet"], 20:28, 60:68] = True
    house = HouseMap("Overhang", 0, 0.0, (100, -200), nav & ~objects.any(axis=0), objects)
    grids = padded_grids(house)
    scene = build_scene(house, grids)
    scene.task = GibsonTask(grids)
    audit_grids = grids_of(scene, scene.task.navgrid)
    distances = audit_grids.goal_channel_distance_m
    assert distances is not None
    by_category = {o.category: o for o in scene.objects}
    chair = overhang_m(by_category["chair"], audit_grids.frame, distances["chair"])
    toilet = overhang_m(by_category["toilet"], audit_grids.frame, distances["toilet"])
    assert chair > OVERHANG_REPORT_M  # the L's corner, 0.6 m from its arms
    assert toilet <= 0.05


def test_no_views_renders_nothing_and_calls_nothing_never_visible() -> None:
    nav = np.zeros((H, W), bool)
    nav[5:55, 5:95] = True
    objects = np.zeros((15, H, W), bool)
    objects[CH["toilet"], 20:28, 60:68] = True
    house = HouseMap("NoViews", 0, 0.0, (100, -200), nav & ~objects.any(axis=0), objects)
    grids = padded_grids(house)
    scene = build_scene(house, grids)
    scene.task = GibsonTask(grids)

    def render(_: object) -> object:
        raise AssertionError("no view was asked for")

    result = audit_scene(
        "NoViews", scene.objects, grids_of(scene, scene.task.navgrid), render, Camera(), views=0
    )  # type: ignore[arg-type]
    (toilet,) = [i for i in result.instances if i.category == "toilet"]
    assert toilet.stand_cells > 0 and toilet.views == 0 and toilet.overhang_m is not None
    assert result.frames == 0 and result.never_visible == []
