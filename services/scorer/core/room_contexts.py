"""Scoring contexts from a simulated room's detections: one context per goal the room holds,
described as the scorer describes a frontier's frames with that goal left out (or one
``no-goal`` context). The data of ``benchmarks/scorer_sim_contexts.py`` and the scorer's
quality benchmark; pure functions over literal detections, so they are tested here."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from objnav.contracts.common import GOAL_CATEGORIES, Detection
from services.scorer.core.descriptions import describe

LENGTH_BUCKETS = {"0": (0, 0), "1-2": (1, 2), "3-4": (3, 4), "5-6": (5, 6), "7-9": (7, 9), "10-12": (10, 12)}


@dataclass(frozen=True)
class RoomFrames:
    """One room's frames as detected.

    ``per_frame``: for each frame, the (category, confidence) of each detection;
    ``goals``: the goal categories the room holds (simulator ground truth), in label order.
    """

    room_id: str
    kind: str
    goals: tuple[str, ...]
    per_frame: tuple[tuple[tuple[str, float], ...], ...]


def room_contexts(room: RoomFrames, labels: Sequence[str] = GOAL_CATEGORIES) -> list[dict[str, Any]]:
    """The benchmark contexts of one room: one per goal label it holds, or one ``no-goal`` context.

    Each context's ``objects`` is the room's description (as the scorer describes a frontier's
    frames) with the expected goal left out; ``also`` lists the room's other goals.
    """
    frames = [
        [
            Detection(category=name, confidence=conf, box_xyxy_px=(0, 0, 0, 0), source="sim")
            for name, conf in f
        ]
        for f in room.per_frame
    ]
    goals = [g for g in labels if g in room.goals]
    note = f"{room.kind}; holds {', '.join(goals) or 'no goal'}; {len(frames)} frames"
    if not goals:
        objects = list(describe(frames).names)
        return [
            {
                "id": f"{room.room_id}/none",
                "objects": objects,
                "expected": None,
                "also": [],
                "kind": "no-goal" if objects else "empty",
                "note": note,
            }
        ]
    out = []
    for goal in goals:
        objects = list(describe(frames, exclude=[goal]).names)
        kind = "empty" if not objects else "clear" if len(goals) == 1 else "ambiguous"
        out.append(
            {
                "id": f"{room.room_id}/{goal}",
                "objects": objects,
                "expected": goal,
                "also": [g for g in goals if g != goal],
                "kind": kind,
                "note": note,
            }
        )
    return out


def summarize(contexts: Sequence[dict[str, Any]], rooms: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Counts and the distribution of context lengths (objects in the description)."""
    kinds: dict[str, int] = {}
    for c in contexts:
        kinds[c["kind"]] = kinds.get(c["kind"], 0) + 1
    lengths = [len(c["objects"]) for c in contexts]
    buckets = {name: sum(lo <= n <= hi for n in lengths) for name, (lo, hi) in LENGTH_BUCKETS.items()}
    expected: dict[str, int] = {}
    for c in contexts:
        if c["expected"] is not None:
            expected[c["expected"]] = expected.get(c["expected"], 0) + 1
    return {
        "houses": len({r["scene"] for r in rooms}),
        "rooms": len(rooms),
        "frames": sum(len(r["frames"]) for r in rooms),
        "contexts": len(contexts),
        "kinds": kinds,
        "expected": expected,
        "length": {
            "min": min(lengths, default=0),
            "median": statistics.median(lengths) if lengths else 0,
            "mean": round(statistics.mean(lengths), 2) if lengths else 0.0,
            "max": max(lengths, default=0),
            "histogram": buckets,
        },
    }


def contexts_of(
    rooms: Sequence[dict[str, Any]], labels: Sequence[str] = GOAL_CATEGORIES
) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for r in rooms:
        frames = tuple(tuple((name, float(conf)) for name, conf in f) for f in r["frames"])
        out += room_contexts(RoomFrames(r["id"], r["kind"], tuple(r["goals"]), frames), labels)
    return out
