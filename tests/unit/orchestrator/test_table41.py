"""benchmarks/table41.py: a run still going is compared on the episodes every setting finished."""

from __future__ import annotations

from typing import Any

from services.orchestrator.core.summary import summarise
from services.orchestrator.run_tables import (
    common_episodes,
    format_sightings,
    load_runs,
    side_by_side,
    sightings,
)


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


def test_paired_comparison_counts_only_the_episodes_where_the_settings_differ() -> None:
    from services.orchestrator.core.paired import compare, format_paired, mcnemar_exact_p

    # episodes 0-9: llm-frontier solves 0-7, nearest-frontier solves 0-5 and 8; 9 solved by neither
    records = [_record("llm-frontier", str(i), i < 8) for i in range(10)]
    records += [_record("nearest-frontier", str(i), i < 6 or i == 8) for i in range(10)]
    records.append(_record("nearest-frontier", "99", True))  # llm-frontier has not run it: not paired
    (row,) = compare(records, "llm-frontier")
    assert (row.other, row.episodes, row.only_reference, row.only_other) == ("nearest-frontier", 10, 2, 1)
    assert (row.reference_sr, row.other_sr) == (0.8, 0.7)
    assert row.mcnemar_p == mcnemar_exact_p(2, 1) == 1.0  # 2 against 1 is no evidence of a difference
    assert abs(row.spl_diff - (-0.05)) < 1e-12  # SPL 0.5 per success: (0.5 - 1.0) / 10
    assert row.spl_diff_low <= row.spl_diff <= row.spl_diff_high
    assert "| nearest-frontier | 10 | 0.800 | 0.700 | 2 | 1 | 1.000 |" in format_paired([row])


def test_mcnemar_exact_p_matches_the_binomial_tail() -> None:
    from services.orchestrator.core.paired import mcnemar_exact_p

    assert mcnemar_exact_p(0, 0) == 1.0
    assert abs(mcnemar_exact_p(0, 5) - 2 / 32) < 1e-12  # all 5 discordant one way: 2 * 0.5**5
    assert abs(mcnemar_exact_p(1, 9) - 2 * 11 / 1024) < 1e-12
    assert mcnemar_exact_p(9, 1) == mcnemar_exact_p(1, 9)


def test_paired_comparison_names_a_missing_reference() -> None:
    import pytest

    from services.orchestrator.core.paired import compare

    with pytest.raises(ValueError, match="llm-frontier"):
        compare([_record("nearest-frontier", "0", True)], "llm-frontier")


def test_goal_sightings_counts_the_frames_that_saw_the_goal(
    tmp_path: Any
) -> None:
    import json

    def episode(name: str, success: bool, steps: int, dtg_m: float, goal_in: list[int]) -> None:
        folder = tmp_path / "episodes" / name
        folder.mkdir(parents=True)
        record = {**_record("llm-frontier", name, success), "steps": steps, "dtg_m": dtg_m,
                  "goal_seen_at_step": goal_in[0] if goal_in else None}  # fmt: skip
        (folder / "result.json").write_text(json.dumps(record))
        keys = [f"f{i}" for i in range(steps + 1)]
        bed = {"category": "bed", "confidence": 0.3}
        detections = {keys[i]: [bed, {"category": "chair", "confidence": 0.9}] for i in goal_in}
        (folder / "trajectory.json").write_text(json.dumps({"frame_keys": keys, "detections": detections}))

    episode("a", False, 12, 4.0, [3])  # one sighting, a stop far away: a false detection
    episode("b", True, 20, 0.0, [5, 6, 7])
    episode("c", False, 500, 6.0, [])
    rows = [sightings(p, 500) for p in sorted((tmp_path / "episodes").iterdir())]
    assert [(r["outcome"], r["frames_with_goal"], r["first_confidence"]) for r in rows] == [
        ("stopped elsewhere", 1, 0.3), ("success", 3, 0.3), ("step limit, goal never seen", 0, None),
    ]  # fmt: skip
    table = format_sightings(rows)
    assert "| stopped elsewhere | 1 | 0 | 1 | 0 |" in table and "| success | 1 | 0 | 0 | 1 |" in table


def test_two_runs_of_the_same_policy_are_told_apart_by_their_names(tmp_path: Any) -> None:
    import json

    for name, success in (("first", False), ("second", True)):
        (tmp_path / name).mkdir()
        record = _record("llm-frontier", "0", success)
        (tmp_path / name / "results.jsonl").write_text(json.dumps(record) + "\n")
    records = load_runs([str(tmp_path / "first"), f"{tmp_path / 'second'}=goal_min_frames_2"])
    summary = summarise(common_episodes(records))
    assert summary["llm-frontier"]["all"].success_rate == 0.0
    assert summary["llm-frontier [goal_min_frames_2]"]["all"].success_rate == 1.0


def test_a_folder_without_results_is_named_and_an_unknown_reference_lists_the_settings(tmp_path: Any) -> None:
    import json

    import pytest

    from services.orchestrator.core.paired import compare

    (tmp_path / "going").mkdir()
    with pytest.raises(FileNotFoundError, match=r"going/results\.jsonl not found.*--report"):
        load_runs([str(tmp_path / "going")])
    (tmp_path / "done").mkdir()
    record = _record("nearest-frontier", "0", True)
    (tmp_path / "done" / "results.jsonl").write_text(json.dumps(record) + "\n")
    records = load_runs([f"{tmp_path / 'done'}=conf025"])
    with pytest.raises(ValueError, match=r"the settings are: 'nearest-frontier \[conf025\]'"):
        compare(records, "nearest-frontier (yolo) [conf025]")
