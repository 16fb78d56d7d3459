"""What the HTTP app and the in-process client share: validate a request, describe, score, cache.

No HTTP and no Redis here: the caller passes a :class:`~services.scorer.cache.ScoreCache`
and, for frames, detections it obtained from the detector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from objnav.contracts.common import GOAL_CATEGORIES, Detection
from objnav.contracts.scorer import (
    DescriptionOut,
    FrontierScore,
    ObjectCountOut,
    ScoreDescriptionsRequest,
    ScoreMode,
    ScoreOptions,
    ScorerError,
    ScoreResponse,
)
from objnav.errors import ObjnavError
from services.scorer.cache import ScoreCache, score_key
from services.scorer.core.descriptions import Description, describe, describe_words, normalise_word
from services.scorer.core.modes import LM_MODES, Scored, ensemble, sentences_for, uniform
from services.scorer.models import Models
from services.scorer.settings import ScorerSettings

FORBIDDEN_MARKS = (",", ".", ";")
"""They would change the sentence's list structure."""


@dataclass(frozen=True)
class Resolved:
    goal: str
    mode: ScoreMode
    labels: tuple[str, ...]
    model: str


@dataclass(frozen=True)
class FrontierInput:
    id: str
    frames: Sequence[Sequence[Detection]]


class ScorerEngine:
    def __init__(self, settings: ScorerSettings, models: Models, cache: ScoreCache) -> None:
        self.settings = settings
        self.models = models
        self.cache = cache

    # -- validation ------------------------------------------------------------
    def _word(self, word: str, what: str) -> str:
        clean = normalise_word(word)
        if (
            not clean
            or len(clean) > self.settings.max_word_chars
            or not clean.isprintable()
            or any(mark in clean for mark in FORBIDDEN_MARKS)
        ):
            raise ObjnavError(
                ScorerError.BAD_WORD,
                f"{what} {word!r} must be 1..{self.settings.max_word_chars} printable characters "
                f"without {' '.join(FORBIDDEN_MARKS)}",
                field=what,
            )
        return clean

    def default_mode(self) -> ScoreMode:
        """The configured default; ``label`` when it needs the embedding model and that is missing."""
        mode = self.settings.default_mode
        if (
            mode == ScoreMode.ENSEMBLE
            and not self.models.available(mode)
            and self.models.available(ScoreMode.LABEL)
        ):
            return ScoreMode.LABEL
        return mode

    def resolve(self, options: ScoreOptions) -> Resolved:
        """Check mode, model, goal and labels against the settings; the model must be loaded."""
        try:
            mode = ScoreMode(options.mode) if options.mode else self.default_mode()
        except ValueError:
            known = ", ".join(m.value for m in ScoreMode)
            raise ObjnavError(
                ScorerError.UNKNOWN_MODE, f"unknown mode {options.mode!r}; known: {known}", known=known
            ) from None
        goal = self._word(options.goal, "goal")
        if options.labels is None:
            labels = list(GOAL_CATEGORIES) + ([goal] if goal not in GOAL_CATEGORIES else [])
        else:
            if not options.labels:
                raise ObjnavError(
                    ScorerError.EMPTY_LABELS, "labels must not be empty (omit it for the default)"
                )
            if len(options.labels) > self.settings.max_labels:
                raise ObjnavError(
                    ScorerError.TOO_MANY_LABELS,
                    f"{len(options.labels)} labels exceed the limit of {self.settings.max_labels}",
                    limit=self.settings.max_labels,
                )
            labels = [self._word(x, "label") for x in options.labels]
            if len(set(labels)) != len(labels):
                raise ObjnavError(ScorerError.BAD_WORD, "labels must be distinct", field="label")
            if goal not in labels:
                raise ObjnavError(
                    ScorerError.GOAL_NOT_IN_LABELS, f"goal {goal!r} is not one of the labels", goal=goal
                )
        self.models.check_mode(mode)
        model = self.models.model_name(mode)
        if options.model is not None and options.model not in {model, self.settings.model}:
            raise ObjnavError(
                ScorerError.UNKNOWN_MODEL,
                f"model {options.model!r} is not loaded; this service runs {model!r}",
                loaded=model,
            )
        return Resolved(goal=goal, mode=mode, labels=tuple(labels), model=model)

    def check_frontier_count(self, count: int) -> None:
        if count == 0:
            raise ObjnavError(ScorerError.NO_FRONTIERS, "give at least one frontier")
        if count > self.settings.max_frontiers:
            raise ObjnavError(
                ScorerError.TOO_MANY_FRONTIERS,
                f"{count} frontiers exceed the limit of {self.settings.max_frontiers}",
                limit=self.settings.max_frontiers,
            )

    def check_ids(self, ids: Sequence[str]) -> None:
        if len(set(ids)) != len(ids):
            raise ObjnavError(ScorerError.DUPLICATE_ID, "frontier ids must be distinct")

    # -- describing ------------------------------------------------------------
    def _options(self) -> dict[str, object]:
        return {"max_objects": self.settings.max_description_objects}

    def describe_objects(self, words: Sequence[str]) -> Description:
        if len(words) > self.settings.max_objects_per_frontier:
            raise ObjnavError(
                ScorerError.TOO_MANY_OBJECTS,
                f"{len(words)} objects exceed the limit of {self.settings.max_objects_per_frontier}",
                limit=self.settings.max_objects_per_frontier,
            )
        return describe_words(
            [self._word(w, "object") for w in words], max_objects=self.settings.max_description_objects
        )

    def describe_frames(self, frames: Sequence[Sequence[Detection]]) -> Description:
        return describe(
            frames,
            min_confidence=self.settings.min_confidence,
            order=self.settings.object_order,
            max_objects=self.settings.max_description_objects,
        )

    # -- scoring ---------------------------------------------------------------
    def score(self, resolved: Resolved, descriptions: Sequence[Description]) -> list[tuple[Scored, bool]]:
        """Each description's result and whether it came from the cache; one model batch for the rest.

        A context is scored once per request however many frontiers share it, so frontiers
        with the same sentence get the same number: the model's output for a row moves with
        its batch in the last bits, and such a tie must not be broken by the batch.
        """
        labels = resolved.labels
        out: list[tuple[Scored, bool] | None] = [None] * len(descriptions)
        todo: dict[str, list[int]] = {}
        for i, d in enumerate(descriptions):
            if d.empty:
                out[i] = (uniform(d, labels), False)
                continue
            key = score_key(resolved.model, resolved.mode, d.context, labels)
            hit = self.cache.get(key)
            if hit is not None and len(hit) == len(labels):
                out[i] = (Scored(np.asarray(hit), sentences_for(d, labels), empty=False), True)
            else:
                todo.setdefault(key, []).append(i)
        if todo:
            batch = [descriptions[same[0]] for same in todo.values()]
            for (key, same), s in zip(todo.items(), self._model_score(resolved, batch), strict=True):
                self.cache.put(key, [float(p) for p in s.probabilities])
                for i in same:
                    out[i] = (s, False)
        return [o for o in out if o is not None]

    def _model_score(self, resolved: Resolved, batch: Sequence[Description]) -> list[Scored]:
        labels = resolved.labels
        language, embedding = self.models.language, self.models.embedding
        if resolved.mode in LM_MODES:
            assert language is not None
            return list(language.score(batch, labels, resolved.mode))
        if resolved.mode == ScoreMode.EMBEDDING:
            assert embedding is not None
            return list(embedding.score(batch, labels))
        assert language is not None and embedding is not None
        return list(ensemble(language.score(batch, labels, ScoreMode.LABEL), embedding.score(batch, labels)))

    def frontier_scores(
        self, resolved: Resolved, ids: Sequence[str], descriptions: Sequence[Description]
    ) -> list[FrontierScore]:
        results = self.score(resolved, descriptions)
        goal_index = resolved.labels.index(resolved.goal)
        return [
            FrontierScore(
                id=fid,
                goal_probability=float(np.clip(s.probabilities[goal_index], 0.0, 1.0)),
                distribution={x: float(p) for x, p in zip(resolved.labels, s.probabilities, strict=True)},
                sentences=list(s.sentences),
                description=description_out(d),
                empty=s.empty,
                cached=cached,
            )
            for fid, d, (s, cached) in zip(ids, descriptions, results, strict=True)
        ]

    def response(self, resolved: Resolved, frontiers: list[FrontierScore]) -> ScoreResponse:
        return ScoreResponse(
            goal=resolved.goal,
            mode=resolved.mode,
            model=resolved.model,
            labels=list(resolved.labels),
            frontiers=frontiers,
        )

    # -- requests --------------------------------------------------------------
    def score_descriptions(self, request: ScoreDescriptionsRequest) -> ScoreResponse:
        self.check_frontier_count(len(request.frontiers))
        self.check_ids([f.id for f in request.frontiers])
        descriptions = [self.describe_objects(f.objects) for f in request.frontiers]
        resolved = self.resolve(request)
        ids = [f.id for f in request.frontiers]
        return self.response(resolved, self.frontier_scores(resolved, ids, descriptions))

    def score_detections(self, resolved: Resolved, frontiers: Sequence[FrontierInput]) -> list[FrontierScore]:
        descriptions = [self.describe_frames(f.frames) for f in frontiers]
        return self.frontier_scores(resolved, [f.id for f in frontiers], descriptions)


def description_out(d: Description) -> DescriptionOut:
    return DescriptionOut(
        objects=[
            ObjectCountOut(
                name=o.name, frames=o.frames, detections=o.detections, max_confidence=o.max_confidence
            )
            for o in d.objects
        ],
        dropped=list(d.dropped),
        per_frame=[list(f) for f in d.per_frame],
        context=d.context,
    )
