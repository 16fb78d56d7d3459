"""The thesis's long-term goal selection among scored frontiers.

Frontiers arrive ordered by cost-utility (best first). The thesis picks the best-scored
frontier if its score exceeds ``high`` (0.3); else the first frontier, in cost-utility
order, whose score exceeds ``low`` (0.1); else the cost-utility best.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

HIGH_SCORE = 0.3
LOW_SCORE = 0.1


@dataclass(frozen=True)
class ScoredFrontier:
    frontier_id: str
    utility: float
    score: float | None
    """The goal's probability from the scorer; None when the frontier was not scored."""


@dataclass(frozen=True)
class Selection:
    frontier_id: str
    rule: str
    """Which branch chose it: 'score>high', 'first score>low', 'utility'."""


def order_by_utility(frontiers: Sequence[ScoredFrontier]) -> list[ScoredFrontier]:
    return sorted(frontiers, key=lambda f: (-f.utility, f.frontier_id))


def select_frontier(
    frontiers: Sequence[ScoredFrontier], high: float = HIGH_SCORE, low: float = LOW_SCORE
) -> Selection:
    if not frontiers:
        raise ValueError("no frontier to select from")
    ordered = order_by_utility(frontiers)
    scored = [f for f in ordered if f.score is not None]
    if scored:
        best = max(scored, key=lambda f: f.score or 0.0)
        if best.score is not None and best.score > high:
            return Selection(best.frontier_id, "score>high")
        for frontier in scored:
            if frontier.score is not None and frontier.score > low:
                return Selection(frontier.frontier_id, "first score>low")
    return Selection(ordered[0].frontier_id, "utility")


def select_max_score(frontiers: Sequence[ScoredFrontier]) -> Selection:
    """The highest-scored frontier (ties: the better cost-utility); the cost-utility best when none
    is scored. The variant ``llm-max-score``: with SmolLM2's flat distributions the thesis's
    thresholds hand most decisions to cost-utility (benchmarks/README.md, decision analysis)."""
    if not frontiers:
        raise ValueError("no frontier to select from")
    ordered = order_by_utility(frontiers)
    scored = [f for f in ordered if f.score is not None]
    if scored:
        best = max(scored, key=lambda f: f.score or 0.0)  # max keeps the first of equals: best utility
        return Selection(best.frontier_id, "max score")
    return Selection(ordered[0].frontier_id, "utility")
