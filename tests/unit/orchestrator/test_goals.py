"""confirmed_goal: the nearest goal instance seen in enough frames, never a single-frame sighting."""

from __future__ import annotations

from objnav.contracts.mapper import ObjectInstance, ObjectsResponse
from services.orchestrator.core.goals import confirmed_goal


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
