"""confirmed_goal: the nearest goal instance seen in enough frames, never a single-frame sighting."""

from __future__ import annotations

import math

from objnav.contracts.mapper import ObjectInstance, ObjectsResponse
from objnav.contracts.planner import Goal, GoalKind
from services.orchestrator.core.goals import confirmed_goal, goal_cells


def _instance(distance_m: float, frames: int) -> ObjectInstance:
    return ObjectInstance(
        category="bed", cells=10, centroid_cell=(5.0, 5.0), x_m=distance_m, y_m=0.0, nearest_cell=(5, 5),
        distance_m=distance_m, max_confidence=0.9, frame_keys=[f"f{i}" for i in range(frames)],
    )  # fmt: skip


def test_the_nearest_instance_seen_often_enough_is_the_goal() -> None:
    near_once, far_twice = _instance(1.0, frames=1), _instance(4.0, frames=2)
    objects = ObjectsResponse(episode_id="e", agent_cell=(0, 0), instances={"bed": [near_once, far_twice]})
    assert confirmed_goal(objects, "bed", min_frames=1) == near_once
    assert confirmed_goal(objects, "bed", min_frames=2) == far_twice
    assert confirmed_goal(objects, "bed", min_frames=3) is None
    assert confirmed_goal(objects, "chair", min_frames=1) is None


def test_the_goal_is_the_outline_or_the_nearest_cell() -> None:
    ring = [(4, 4), (4, 5), (4, 6), (5, 4), (5, 6), (6, 4), (6, 5), (6, 6)]
    with_outline = _instance(1.0, frames=2).model_copy(update={"outline": ring, "nearest_cell": (5, 4)})
    assert goal_cells(with_outline) == ring
    assert goal_cells(_instance(1.0, frames=2)) == [(5, 5)]  # a mapper that sent no outline


def test_an_outline_longer_than_the_planner_takes_is_thinned_evenly_keeping_the_nearest_cell() -> None:
    """A 3,001 x 3,001 square's edge (12,000 cells) against the contract's 10,000 goal cells."""
    side = range(3001)
    edge = sorted({(r, c) for r in side for c in (0, 3000)} | {(r, c) for r in (0, 3000) for c in side})
    huge = _instance(1.0, frames=2).model_copy(update={"outline": edge, "nearest_cell": (1500, 0)})
    cells = goal_cells(huge)
    Goal(kind=GoalKind.OBJECT, cells=cells)  # the planner's contract accepts it
    assert cells[0] == (1500, 0) and len(set(cells)) == len(cells)
    kept = set(cells)
    assert all(min(math.dist(e, k) for k in kept if abs(k[0] - e[0]) <= 3) <= 3 for e in edge[::29])
