"""benchmarks/table41.py: a run still going is compared on the episodes every setting finished."""

from __future__ import annotations

from typing import Any

from benchmarks.table41 import common_episodes, side_by_side
from services.orchestrator.core.summary import summarise


def _record(policy: str, file_id: str, success: bool, detector: str = "yolo") -> dict[str, Any]:
    return {
        "episode_key": f"gibson:A/bed/file-{file_id}/{policy}/{detector}", "scene": "gibson:A",
        "goal": "bed", "episode_index": 0, "file_episode_id": file_id, "policy": policy,
        "detector": detector, "success": success, "spl": 0.5 if success else 0.0,
        "dtg_m": 0.0 if success else 3.0, "failure_reason": None,
    }  # fmt: skip


def test_only_episodes_every_setting_finished_are_counted() -> None:
    records = [
        _record("llm-frontier", "0", True),
        _record("llm-frontier", "1", True),  # nearest-frontier has not run episode 1 yet
        _record("nearest-frontier", "0", False),
        _record("llm-frontier", "0", False, detector="ground-truth"),
    ]
    kept = common_episodes(records)
    assert sorted((r["policy"], r["detector"]) for r in kept) == [
        ("llm-frontier", "ground-truth"), ("llm-frontier", "yolo"), ("nearest-frontier", "yolo"),
    ]  # fmt: skip
    table = side_by_side(summarise(kept), houses=1)
    assert "| llm-frontier | 1 | 1 | 1.000 | 0.500 | 0.000 | 0.784 | 0.393 | 0.750 |" in table
    assert "| llm-frontier (ground-truth) | 1 | 1 | 0.000 | 0.000 | 3.000 | - | - | - |" in table


def test_outcomes_tell_a_stop_short_of_the_region_from_the_step_limit() -> None:
    from services.orchestrator.core.summary import OUTCOMES, format_outcomes, outcomes

    def ended(file_id: str, success: bool, steps: int, dtg_m: float, seen: int | None) -> dict[str, Any]:
        return {**_record("llm-frontier", file_id, success), "steps": steps, "dtg_m": dtg_m,
                "goal_seen_at_step": seen}  # fmt: skip

    records = [
        ended("0", True, 40, 0.0, 10),
        ended("1", False, 12, 0.39, 2),  # stopped at an occluder just outside the region
        ended("2", False, 60, 2.5, 22),  # stopped at the wrong object
        ended("3", False, 500, 3.7, 139),  # saw it, never got there
        ended("4", False, 500, 8.4, None),  # never saw it
        {**ended("5", False, 7, 0.0, None), "failure_reason": "planner: UPSTREAM_UNAVAILABLE"},
    ]
    counts = outcomes(records, max_steps=500)["llm-frontier"]
    assert list(counts.values()) == [1, 1, 1, 1, 1, 1] and list(counts) == list(OUTCOMES)
    assert outcomes(records[3:4], max_steps=1000)["llm-frontier"]["stopped elsewhere"] == 1
    assert "| llm-frontier | 1 | 1 | 1 | 1 | 1 | 1 |" in format_outcomes(outcomes(records, 500))
