"""The house generator: deterministic, varied, furnished the way homes are, fully connected."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from objnav.contracts.common import AGENT_HEIGHT_M, AGENT_RADIUS_M, GOAL_CATEGORIES
from services.sim.core.layout import MAX_ROOMS, MIN_ROOMS, RoomKind
from services.sim.core.meshes import BUILDERS
from services.sim.core.navgrid import build_navgrid
from services.sim.core.procgen import generate_house, parse_seed, plan_house
from services.sim.splits import VALIDATION_SEEDS

SAMPLE_VALIDATION = VALIDATION_SEEDS[:40]


def _fingerprint(seed: int) -> list[tuple[str, float, float, float]]:
    scene = generate_house(seed)
    return [
        (o.category, *o.box.center_xy, float(sum(p.mesh.vertices.sum() for p in o.parts)))
        for o in scene.objects
    ]


def test_same_seed_same_house_and_other_seed_other_house() -> None:
    assert _fingerprint(7) == _fingerprint(7)
    assert _fingerprint(7) != _fingerprint(8)


def test_scene_id_parsing() -> None:
    assert parse_seed("procgen:42") == 42
    for bad in ("procgen:", "procgen:-1", "procgen:4x", "file:42", "procgen:99999999999"):
        with pytest.raises(ValueError):
            parse_seed(bad)


def test_room_counts_kinds_and_goal_categories_across_validation_seeds() -> None:
    kinds: Counter[str] = Counter()
    categories: set[str] = set()
    missing_some_goal = 0
    for seed in SAMPLE_VALIDATION:
        layout, placed, _ = plan_house(seed)
        assert MIN_ROOMS <= len(layout.rooms) <= MAX_ROOMS
        kinds.update(r.kind for r in layout.rooms)
        present = {p.category for p in placed}
        categories |= present
        missing_some_goal += not set(GOAL_CATEGORIES) <= present
    assert set(kinds) == set(RoomKind)
    assert set(GOAL_CATEGORIES) <= categories
    assert len(categories) >= 16
    assert categories <= set(BUILDERS)


def test_furniture_follows_room_kind() -> None:
    by_kind: dict[str, Counter[str]] = {}
    for seed in SAMPLE_VALIDATION[:20]:
        layout, placed, _ = plan_house(seed)
        for p in placed:
            by_kind.setdefault(layout.rooms[p.room_index].kind, Counter())[p.category] += 1
    assert by_kind[RoomKind.BEDROOM]["bed"] > 0 and by_kind[RoomKind.BEDROOM]["nightstand"] > 0
    assert by_kind[RoomKind.BATHROOM]["toilet"] > 0 and by_kind[RoomKind.BATHROOM]["sink"] > 0
    assert by_kind[RoomKind.KITCHEN]["refrigerator"] > 0 and by_kind[RoomKind.KITCHEN]["oven"] > 0
    assert by_kind[RoomKind.LIVING_ROOM]["couch"] > 0 and by_kind[RoomKind.LIVING_ROOM]["tv"] > 0
    assert by_kind[RoomKind.OFFICE]["desk"] > 0
    for kind, counts in by_kind.items():
        if kind != RoomKind.BATHROOM:
            assert counts["toilet"] == 0, kind
        if kind != RoomKind.BEDROOM:
            assert counts["bed"] == 0, kind


@pytest.mark.parametrize("seed", [0, 1, 100000, 100001, 100002])
def test_every_room_reachable_and_floor_area_in_range(seed: int) -> None:
    scene = generate_house(seed)
    nav = build_navgrid(scene, AGENT_RADIUS_M, AGENT_HEIGHT_M)
    assert 60.0 <= nav.navigable_area_m2() <= 250.0
    labels, _ = ndimage.label(nav.navigable)
    main = np.argmax(np.bincount(labels.ravel())[1:]) + 1
    for room in scene.rooms:
        (x0, y0), (x1, y1) = room.polygon_xy[0], room.polygon_xy[2]
        r0, c0 = nav.frame.cell_of(x0, y1)
        r1, c1 = nav.frame.cell_of(x1, y0)
        assert (labels[r0:r1, c0:c1] == main).any(), f"{room.kind} {room.index} unreachable in seed {seed}"


def test_objects_are_multi_part_meshes_with_instance_ids() -> None:
    scene = generate_house(3)
    ids = [o.instance_id for o in scene.objects]
    assert ids == list(range(1, len(ids) + 1))
    for obj in scene.objects:
        assert obj.parts and all(len(p.mesh.faces) >= 12 for p in obj.parts)
    chairs = [o for o in scene.objects if o.category in ("chair", "bed", "couch")]
    assert all(sum(len(p.mesh.faces) for p in o.parts) >= 5 * 12 for o in chairs)
