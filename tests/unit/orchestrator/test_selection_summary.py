"""The thesis's frontier selection rule and the Table 4.1-style summary."""

from __future__ import annotations

import math

import pytest

from services.orchestrator.core.selection import ScoredFrontier, select_frontier, select_max_score
from services.orchestrator.core.summary import format_table, summarise


def test_best_score_above_high_wins_even_with_low_utility() -> None:
    frontiers = [ScoredFrontier("f1", 30, 0.2), ScoredFrontier("f2", 5, 0.6), ScoredFrontier("f3", 20, 0.1)]
    assert select_frontier(frontiers).frontier_id == "f2"


def test_max_score_takes_the_highest_score_below_the_thesis_thresholds() -> None:
    frontiers = [
        ScoredFrontier("f1", 40, 0.12),
        ScoredFrontier("f2", 5, 0.25),
        ScoredFrontier("f3", 20, None),
    ]
    assert select_frontier(frontiers).frontier_id == "f1"  # the thesis: first above 0.1 by utility
    assert select_max_score(frontiers) == select_max_score(list(reversed(frontiers)))
    assert select_max_score(frontiers).frontier_id == "f2"


def test_max_score_ties_go_to_utility_and_unscored_to_cost_utility() -> None:
    tie = [ScoredFrontier("f1", 10, 0.2), ScoredFrontier("f2", 30, 0.2)]
    assert select_max_score(tie).frontier_id == "f2"
    unscored = [ScoredFrontier("f1", 10, None), ScoredFrontier("f2", 30, None)]
    assert (select_max_score(unscored).frontier_id, select_max_score(unscored).rule) == ("f2", "utility")


def test_otherwise_first_in_utility_order_above_low() -> None:
    frontiers = [
        ScoredFrontier("f1", 10, 0.15),
        ScoredFrontier("f2", 40, 0.05),
        ScoredFrontier("f3", 20, 0.25),
    ]
    chosen = select_frontier(frontiers)
    assert (chosen.frontier_id, chosen.rule) == ("f3", "first score>low")


def test_otherwise_the_cost_utility_best() -> None:
    frontiers = [
        ScoredFrontier("f1", 10, 0.05),
        ScoredFrontier("f2", 40, 0.08),
        ScoredFrontier("f3", 20, None),
    ]
    chosen = select_frontier(frontiers)
    assert (chosen.frontier_id, chosen.rule) == ("f2", "utility")


def test_no_frontier_is_an_error() -> None:
    with pytest.raises(ValueError):
        select_frontier([])


def _record(
    policy: str, goal: str, success: bool, spl: float, dtg: float, **extra: object
) -> dict[str, object]:
    return {"policy": policy, "goal": goal, "success": success, "spl": spl, "dtg_m": dtg, **extra}


def test_summary_means_and_system_failures_apart() -> None:
    records = [
        _record("llm-frontier", "bed", True, 0.8, 0.05),
        _record("llm-frontier", "bed", False, 0.0, 2.0),
        _record("llm-frontier", "tv", True, 0.5, 0.0),
        _record("llm-frontier", "tv", False, 0.0, 0.0, failure_reason="planner unavailable"),
        _record("llm-frontier", "tv", True, 1.0, 0.0, detector="ground-truth"),
    ]
    summary = summarise(records)
    cell = summary["llm-frontier"]["all"]
    assert cell.episodes == 3 and cell.system_failures == 1
    assert cell.success_rate == pytest.approx(2 / 3)
    assert cell.spl == pytest.approx(1.3 / 3)
    assert cell.dtg_m == pytest.approx(2.05 / 3)
    assert summary["llm-frontier"]["bed"].success_rate == 0.5
    assert summary["llm-frontier (ground-truth)"]["all"].episodes == 1
    only_failures = summarise([records[3]])["llm-frontier"]["all"]
    assert only_failures.episodes == 0 and math.isnan(only_failures.success_rate)
    table = format_table(summary)
    assert "| llm-frontier | 3 | 0.667 | 0.433 | 0.683 | 1 |" in table
    assert "bed" in table and "tv" in table
