"""The episode loop's memory of frontiers it reached or could not reach, on literal frontiers."""

from __future__ import annotations

from services.orchestrator.core.frontier_memory import FrontierMemory
from tests.unit.orchestrator.literals import frontier as _frontier


def test_a_reached_frontier_is_never_offered_again_even_under_a_new_id() -> None:
    memory = FrontierMemory()
    memory.reached((100, 100))
    same_place_grown = _frontier(103, 104)  # the chain gained cells: new candidate cell, new id
    elsewhere = _frontier(100, 130)  # 1.5 m away
    kept, left_out = memory.split([same_place_grown, elsewhere], step=400)
    assert kept == [elsewhere]
    assert left_out == {"r103c104": "reached"}


def test_an_unreachable_frontier_comes_back_after_its_cool_down() -> None:
    memory = FrontierMemory()
    assert memory.unreachable((50, 60), step=10, cooldown_steps=20) == 30
    frontier = _frontier(50, 62)
    assert memory.avoided(frontier, step=29) == "unreachable"
    assert memory.avoided(frontier, step=30) is None


def test_a_place_found_unreachable_again_waits_twice_as_long_each_time() -> None:
    memory = FrontierMemory()
    assert memory.unreachable((50, 60), step=0, cooldown_steps=20) == 20
    assert memory.unreachable((52, 61), step=20, cooldown_steps=20) == 60  # same place, new id
    assert memory.unreachable((50, 60), step=60, cooldown_steps=20) == 140
    frontier = _frontier(51, 60)
    assert memory.avoided(frontier, step=139) == "unreachable"
    assert memory.avoided(frontier, step=140) is None
    # another place keeps the first cool-down
    assert memory.unreachable((50, 100), step=60, cooldown_steps=20) == 80
