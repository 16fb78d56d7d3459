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
