"""llm-value asks the scorer for each object list's goal probability, read among the unnamed labels."""

from __future__ import annotations

import numpy as np
import pytest

from objnav.contracts.common import GOAL_CATEGORIES
from objnav.contracts.scorer import (
    DescriptionOut,
    FrontierScore,
    ObjectCountOut,
    ScoreDescriptionsRequest,
    ScoreMode,
    ScoreResponse,
)
from services.orchestrator.core.value import ValueConfig
from services.orchestrator.policies import PolicyContext, score_words_with

LIVING_ROOM = {"chair": 0.02, "couch": 0.45, "potted plant": 0.03, "bed": 0.02, "toilet": 0.03, "tv": 0.45}
BATHROOM_SIDE = {"chair": 0.15, "couch": 0.15, "potted plant": 0.15, "bed": 0.15, "toilet": 0.25, "tv": 0.15}


def fake_scorer(request: ScoreDescriptionsRequest) -> ScoreResponse:
    """'couch'+'tv' copies its named labels; 'sink' leans to toilet."""
    out = []
    for f in request.frontiers:
        dist = LIVING_ROOM if "couch" in f.objects else BATHROOM_SIDE
        named = [ObjectCountOut(name=w, frames=1, detections=1, max_confidence=1.0) for w in f.objects]
        out.append(
            FrontierScore(
                id=f.id,
                goal_probability=dist[request.goal],
                distribution=dist,
                sentences=[],
                description=DescriptionOut(objects=named, context="A room containing"),
                empty=False,
            )
        )
    labels = list(GOAL_CATEGORIES)
    return ScoreResponse(goal=request.goal, mode=ScoreMode.LABEL, model="m", labels=labels, frontiers=out)


def context(config: ValueConfig) -> PolicyContext:
    def no_objects():  # type: ignore[no-untyped-def]
        raise AssertionError("not asked")

    return PolicyContext(
        goal_category="toilet",
        step=0,
        agent_cell=(0, 0),
        rng=np.random.default_rng(0),
        frames=[],
        detections={},
        score=fake_scorer,
        objects=no_objects,
        value_config=config,
    )


def test_the_goal_probability_of_a_list_naming_other_goals_is_read_among_the_rest() -> None:
    score = score_words_with(context(ValueConfig()))
    living, sink = score([("couch", "tv"), ("sink",)])
    assert living == pytest.approx(0.03 / 0.10 * 4 / 6)  # 0.2, above an empty frame's 1/6
    assert sink == pytest.approx(0.25)  # nothing named: the scorer's own figure


def test_the_first_pilots_reading_is_kept_behind_the_switch() -> None:
    score = score_words_with(context(ValueConfig(among_unseen_labels=False)))
    assert score([("couch", "tv"), ("sink",)]) == pytest.approx([0.03, 0.25])
