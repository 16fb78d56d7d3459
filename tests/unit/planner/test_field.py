"""The distance field over the part of the map it reaches: the same values as over the whole map."""

from __future__ import annotations

import numpy as np
import pytest

from services.planner.core.field import component_labels, distance_field, distance_field_over, reached_by


def rooms_map(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A 200 x 200 grid: a walled room with a door, a sealed room, speckle; seeds in the first room."""
    rng = np.random.default_rng(seed)
    trav = np.ones((200, 200), bool)
    trav[40:42, 20:120] = trav[120:122, 20:120] = False  # walls of room A (rows 42-119)
    trav[40:122, 20:22] = trav[40:122, 118:120] = False
    trav[70:80, 118:120] = True  # room A's door, to the open map
    trav[140:142, 130:190] = trav[190:192, 130:190] = False  # room B, sealed
    trav[140:192, 130:132] = trav[140:192, 188:190] = False
    trav &= rng.random(trav.shape) > 0.03
    seeds = np.zeros_like(trav)
    seeds[60:64, 40:44] = True
    seeds[160:163, 150:153] = True  # and some in the sealed room
    return trav, seeds & trav


@pytest.mark.parametrize("seed", range(4))
def test_the_field_over_the_reached_box_is_the_field_over_the_whole_map(seed: int) -> None:
    trav, seeds = rooms_map(seed)
    whole = distance_field(trav, seeds)
    reach = reached_by(component_labels(trav), seeds)
    assert np.array_equal(np.isfinite(whole), reach)  # FMM reaches exactly the seeds' components
    assert np.array_equal(distance_field_over(trav, seeds, reach), whole)


def test_a_sealed_room_is_not_reached_from_outside() -> None:
    trav, _ = rooms_map(0)
    labels = component_labels(trav)
    outside = np.zeros_like(trav)
    outside[5, 5] = True
    reach = reached_by(labels, outside)
    assert reach[100, 150] and reach[60, 40]  # the open map and, through its door, room A
    assert not reach[165, 160]  # the sealed room
    field = distance_field_over(trav, outside, reach)
    assert np.isfinite(field[60, 40]) and np.isinf(field[165, 160])


def test_a_small_reached_part_is_computed_in_its_box_only() -> None:
    trav = np.zeros((300, 300), bool)
    trav[10:30, 10:40] = True  # one small open area in a blocked map
    seeds = np.zeros_like(trav)
    seeds[20, 20] = True
    reach = reached_by(component_labels(trav), seeds)
    field = distance_field_over(trav, seeds, reach)
    assert field[20, 35] == pytest.approx(15.0, abs=0.5)
    assert np.isinf(field[100:, :]).all()
    with pytest.raises(ValueError):
        distance_field_over(trav, seeds, np.zeros_like(trav))
