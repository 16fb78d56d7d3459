"""Contexts of the scorer's quality benchmark built from a simulator room's detections
(services/scorer/core/room_contexts.py, used by benchmarks/scorer_sim_contexts.py):
literal rooms, no rendering."""

from __future__ import annotations

from typing import Any

from services.scorer.core.room_contexts import RoomFrames, contexts_of, room_contexts, summarize

LIVING = RoomFrames(
    room_id="procgen:1/room0",
    kind="living room",
    goals=("couch", "tv"),
    per_frame=(
        (("couch", 0.9), ("coffee table", 0.8), ("tv", 0.7)),
        (("couch", 0.6), ("potted plant", 0.5)),
        (("tv", 0.95),),
        (),
    ),
)


def test_one_context_per_goal_the_room_holds_in_label_order() -> None:
    contexts = room_contexts(LIVING)
    assert [c["expected"] for c in contexts] == ["couch", "tv"]  # GOAL_CATEGORIES order
    assert [c["id"] for c in contexts] == ["procgen:1/room0/couch", "procgen:1/room0/tv"]
    # a detected goal the room does not hold (potted plant seen through a door) is no context
    assert all(c["expected"] != "potted plant" for c in contexts)


def test_the_expected_goal_is_left_out_and_the_rest_kept_in_frequency_order() -> None:
    couch, tv = room_contexts(LIVING)
    # tv: 2 frames; coffee table and potted plant: 1 frame each, the more confident first
    assert couch["objects"] == ["tv", "coffee table", "potted plant"]
    assert tv["objects"] == ["couch", "coffee table", "potted plant"]
    assert couch["also"] == ["tv"] and tv["also"] == ["couch"]
    assert couch["kind"] == tv["kind"] == "ambiguous"  # the room holds two goal categories


def test_a_room_with_one_goal_is_clear_and_one_seeing_nothing_else_is_empty() -> None:
    bathroom = RoomFrames("procgen:1/room1", "bathroom", ("toilet",), ((("sink", 0.8), ("toilet", 0.9)),))
    (context,) = room_contexts(bathroom)
    assert (context["expected"], context["objects"], context["kind"], context["also"]) == (
        "toilet",
        ["sink"],
        "clear",
        [],
    )
    only_goal = RoomFrames("procgen:1/room2", "bathroom", ("toilet",), ((("toilet", 0.9),), ()))
    (context,) = room_contexts(only_goal)
    assert (context["expected"], context["objects"], context["kind"]) == ("toilet", [], "empty")


def test_a_room_holding_no_goal_gives_one_no_goal_context() -> None:
    kitchen = RoomFrames("procgen:1/room3", "kitchen", (), ((("oven", 0.7), ("sink", 0.8)), (("sink", 0.6),)))
    (context,) = room_contexts(kitchen)
    assert context["id"] == "procgen:1/room3/none"
    assert (context["expected"], context["objects"], context["kind"]) == (None, ["sink", "oven"], "no-goal")
    (blank,) = room_contexts(RoomFrames("procgen:1/room4", "hallway", (), ((), ())))
    assert (blank["expected"], blank["objects"], blank["kind"]) == (None, [], "empty")


def test_descriptions_are_capped_like_the_scorers() -> None:
    many = tuple((f"object {i}", 0.5) for i in range(20))
    (context,) = room_contexts(RoomFrames("procgen:1/room5", "office", ("chair",), (many,)))
    assert context["objects"] == [f"object {i}" for i in range(12)]


def test_contexts_of_stored_rooms_and_their_summary() -> None:
    rooms: list[dict[str, Any]] = [
        {
            "id": "procgen:1/room0",
            "scene": "procgen:1",
            "kind": "bedroom",
            "goals": ["chair", "bed"],
            "frames": [[["nightstand", 0.9], ["bed", 0.8]], [["chair", 0.7]]],
        },
        {"id": "procgen:2/room0", "scene": "procgen:2", "kind": "hallway", "goals": [], "frames": [[]]},
    ]
    contexts = contexts_of(rooms)
    assert [(c["id"], c["objects"]) for c in contexts] == [
        ("procgen:1/room0/chair", ["nightstand", "bed"]),
        ("procgen:1/room0/bed", ["nightstand", "chair"]),
        ("procgen:2/room0/none", []),
    ]
    summary = summarize(contexts, rooms)
    assert (summary["houses"], summary["rooms"], summary["frames"], summary["contexts"]) == (2, 2, 3, 3)
    assert summary["kinds"] == {"ambiguous": 2, "empty": 1}
    assert summary["expected"] == {"chair": 1, "bed": 1}
    assert summary["length"]["histogram"] == {"0": 1, "1-2": 2, "3-4": 0, "5-6": 0, "7-9": 0, "10-12": 0}
