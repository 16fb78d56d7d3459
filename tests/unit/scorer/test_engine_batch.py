"""A frontier's score must not depend on which other frontiers share its request.

The real models' outputs move in the last bits with a row's place in the batch (measured:
SmolLM2 ``ensemble`` gave 0.12685312566826693 and 0.1268531256682667 to the same sentence in
one batch of five). The fake model here does that on purpose, and a lot, so a tie between
frontiers that share a context would be broken by batch position if the engine let it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from objnav.contracts.scorer import ScoreDescriptionsRequest, ScoreMode
from services.scorer.cache import MemoryScoreCache
from services.scorer.core.descriptions import Description
from services.scorer.core.modes import Scored, sentences_for
from services.scorer.engine import ScorerEngine
from services.scorer.settings import ScorerSettings


class PositionalLM:
    """P(label) from the context's length, nudged by the row's index in the batch."""

    def __init__(self) -> None:
        self.batches: list[list[str]] = []

    def score(self, batch: Sequence[Description], labels: Sequence[str], mode: ScoreMode) -> list[Scored]:
        self.batches.append([d.context for d in batch])
        out = []
        for row, d in enumerate(batch):
            logits = np.arange(len(labels), dtype=float) * (len(d.context) % 7) / 10 + row * 1e-3 * np.eye(
                len(labels)
            )[0]
            p = np.exp(logits) / np.exp(logits).sum()
            out.append(Scored(p, sentences_for(d, labels), empty=False))
        return out


class FakeModels:
    def __init__(self) -> None:
        self.language = PositionalLM()
        self.embedding = None

    def check_mode(self, mode: ScoreMode) -> None:
        assert mode == ScoreMode.LABEL

    def available(self, mode: ScoreMode) -> bool:
        return mode == ScoreMode.LABEL

    def model_name(self, mode: ScoreMode) -> str:
        return "positional"


def request(*objects: list[str]) -> ScoreDescriptionsRequest:
    return ScoreDescriptionsRequest(
        goal="bed",
        mode="label",
        frontiers=[{"id": f"f{i}", "objects": o} for i, o in enumerate(objects)],
    )


def engine() -> tuple[ScorerEngine, PositionalLM]:
    models = FakeModels()
    return ScorerEngine(ScorerSettings(), models, MemoryScoreCache()), models.language  # type: ignore[arg-type]


LIVING = ["couch", "tv", "potted plant"]
BATH = ["toilet", "sink"]


def test_frontiers_sharing_a_context_get_the_same_score() -> None:
    scorer, lm = engine()
    frontiers = scorer.score_descriptions(request(LIVING, BATH, LIVING, ["chair"], LIVING)).frontiers
    living = [f.goal_probability for f in frontiers if f.id in {"f0", "f2", "f4"}]
    assert living[0] == living[1] == living[2]
    assert len(lm.batches) == 1 and len(lm.batches[0]) == 3  # each sentence went to the model once


def test_a_score_does_not_depend_on_what_was_cached_before() -> None:
    """Two runs whose caches differ (another episode came first) pick the same frontier."""
    first, _ = engine()
    first.score_descriptions(request(BATH))  # an earlier episode cached the bathroom
    warm = first.score_descriptions(request(BATH, LIVING, LIVING)).frontiers
    cold = engine()[0].score_descriptions(request(BATH, LIVING, LIVING)).frontiers
    assert warm[1].goal_probability == warm[2].goal_probability
    assert cold[1].goal_probability == cold[2].goal_probability
    assert [f.cached for f in warm] == [True, False, False]
