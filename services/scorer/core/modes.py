"""Scoring modes: from descriptions and a label set to a probability of each label per description.

Language-model modes (:class:`LanguageScorer`) score the thesis sentences
"A room containing o1, ..., and L." in one batch per request (see
:mod:`~services.scorer.core.scoring`); the embedding mode (:class:`EmbeddingScorer`)
compares sentence embeddings. A description with no objects gets the uniform
distribution without running any model (no evidence either way) and is flagged.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from objnav.contracts.scorer import ScoreMode
from services.scorer.core.descriptions import Description, room_sentence, sentence, sentence_parts
from services.scorer.core.logprobs import SentenceLogProbs, Strategy, softmax, tokenize

LM_MODES = (ScoreMode.THESIS, ScoreMode.LABEL, ScoreMode.LABEL_CALIBRATED)


@dataclass(frozen=True)
class Scored:
    """One description's result: ``probabilities`` (L,) in label order, summing to 1."""

    probabilities: npt.NDArray[np.float64]
    sentences: tuple[str, ...]
    empty: bool


def sentences_for(description: Description, labels: Sequence[str]) -> tuple[str, ...]:
    return tuple(sentence(description.names, label) for label in labels)


def uniform(description: Description, labels: Sequence[str]) -> Scored:
    n = len(labels)
    return Scored(np.full(n, 1.0 / n), sentences_for(description, labels), empty=True)


class LanguageScorer:
    """The ``thesis``, ``label`` and ``label-calibrated`` modes on one causal LM.

    Calls are serialised by a lock: a forward pass already uses every core, and
    two at once would only slow both down.

    ``model`` is a transformers causal LM (run by :mod:`~services.scorer.core.scoring`, torch)
    or anything with that module's ``score_continuations`` as a method
    (:class:`~services.scorer.core.onnx_models.OnnxCausalLM`).
    """

    def __init__(self, model: Any, tokenizer: Any, strategy: Strategy = Strategy.TREE) -> None:
        self.model = model
        self.tokenizer = tokenizer
        self.strategy = strategy
        self._lock = threading.Lock()
        pad = getattr(tokenizer, "pad_token_id", None) or getattr(tokenizer, "eos_token_id", None)
        self._pad_id = int(pad or 0)

    def logits(
        self, contexts: Sequence[str], labels: Sequence[str], mode: ScoreMode
    ) -> npt.NDArray[np.float64]:
        """Per context (F) and label (L) the pre-softmax score of ``mode``, shape (F, L)."""
        if mode not in LM_MODES:
            raise ValueError(f"{mode} is not a language-model mode")
        calibrated = mode == ScoreMode.LABEL_CALIBRATED
        # The prior is the object-free prefix "A room containing" + " L.", scored in the same batch.
        rows = [*contexts, sentence_parts([], "")[0]] if calibrated else list(contexts)
        prefix_ids = [tokenize(self.tokenizer, c) for c in rows]
        label_ids = [tokenize(self.tokenizer, sentence_parts([], label)[1]) for label in labels]
        with self._lock:
            result = self._score_continuations(prefix_ids, label_ids, need_prefix=mode == ScoreMode.THESIS)
        if mode == ScoreMode.THESIS:
            return result.sentence_mean_logprob()
        if mode == ScoreMode.LABEL:
            return result.label_logprob
        relative: npt.NDArray[np.float64] = result.label_logprob[:-1] - result.label_logprob[-1][None, :]
        return relative

    def _score_continuations(
        self, prefix_ids: list[list[int]], label_ids: list[list[int]], need_prefix: bool
    ) -> SentenceLogProbs:
        options: dict[str, Any] = {
            "pad_id": self._pad_id, "strategy": self.strategy, "need_prefix": need_prefix
        }
        if hasattr(self.model, "score_continuations"):
            own: SentenceLogProbs = self.model.score_continuations(prefix_ids, label_ids, **options)
            return own
        from services.scorer.core import scoring  # torch: imported only for a torch model

        return scoring.score_continuations(self.model, prefix_ids, label_ids, **options)

    def score(
        self, descriptions: Sequence[Description], labels: Sequence[str], mode: ScoreMode
    ) -> list[Scored]:
        out: list[Scored | None] = [None] * len(descriptions)
        todo = [i for i, d in enumerate(descriptions) if not d.empty]
        for i, d in enumerate(descriptions):
            if d.empty:
                out[i] = uniform(d, labels)
        if todo:
            probs = softmax(self.logits([descriptions[i].context for i in todo], labels, mode))
            for row, i in enumerate(todo):
                out[i] = Scored(probs[row], sentences_for(descriptions[i], labels), empty=False)
        return [s for s in out if s is not None]


class EmbeddingScorer:
    """The ``embedding`` mode: softmax over labels of cos(description, "A room containing a L.") / T.

    ``encoder`` is a sentence-transformers model (all-MiniLM-L6-v2 by default).
    """

    def __init__(self, encoder: Any, temperature: float = 0.05, max_cached_labels: int = 4096) -> None:
        if temperature <= 0:
            raise ValueError("temperature must be > 0")
        self.encoder = encoder
        self.temperature = temperature
        self._lock = threading.Lock()
        # Label sentences repeat in every request: their embeddings are computed once.
        self._label_embeddings: OrderedDict[str, npt.NDArray[np.float64]] = OrderedDict()
        self.max_cached_labels = max_cached_labels

    def _encode(self, texts: Sequence[str]) -> npt.NDArray[np.float64]:
        out: npt.NDArray[np.float64] = np.asarray(
            self.encoder.encode(list(texts), normalize_embeddings=True), dtype=np.float64
        )
        return out

    def label_embeddings(self, labels: Sequence[str]) -> npt.NDArray[np.float64]:
        """(L, D) embeddings of each label's sentence; call with the lock held."""
        missing = [x for x in dict.fromkeys(labels) if x not in self._label_embeddings]
        if missing:
            for label, row in zip(missing, self._encode([self.label_text(x) for x in missing]), strict=True):
                self._label_embeddings[label] = row
        rows = []
        for label in labels:
            self._label_embeddings.move_to_end(label)
            rows.append(self._label_embeddings[label])
        while len(self._label_embeddings) > self.max_cached_labels:
            self._label_embeddings.popitem(last=False)
        return np.stack(rows)

    @staticmethod
    def description_text(description: Description) -> str:
        return room_sentence(description.names)

    @staticmethod
    def label_text(label: str) -> str:
        return f"A room containing {label}."

    def score(self, descriptions: Sequence[Description], labels: Sequence[str]) -> list[Scored]:
        todo = [d for d in descriptions if not d.empty]
        probs: npt.NDArray[np.float64] = np.zeros((0, len(labels)))
        if todo:
            with self._lock:
                label_emb = self.label_embeddings(labels)
                emb = self._encode([self.description_text(d) for d in todo])
            similarity = emb @ label_emb.T
            probs = softmax(similarity / self.temperature)
        out: list[Scored] = []
        row = 0
        for d in descriptions:
            if d.empty:
                out.append(uniform(d, labels))
                continue
            label_texts = tuple(f"{self.description_text(d)} | {self.label_text(x)}" for x in labels)
            out.append(Scored(probs[row], label_texts, empty=False))
            row += 1
        return out


def product_of_experts(
    first: npt.NDArray[np.float64], second: npt.NDArray[np.float64], weight: float = 0.5
) -> npt.NDArray[np.float64]:
    """softmax(weight * log first + (1 - weight) * log second), along the last axis.

    The ``ensemble`` mode: the LM and the embedding model fail on different goals (on the
    quality benchmark, ``label`` ranks bedrooms poorly and ``embedding`` living rooms), and a
    label both find likely wins.
    """
    tiny = np.finfo(np.float64).tiny
    logits = weight * np.log(np.maximum(first, tiny)) + (1 - weight) * np.log(np.maximum(second, tiny))
    return softmax(logits)


def ensemble(language: Sequence[Scored], embedding: Sequence[Scored]) -> list[Scored]:
    """Combine each description's ``label`` and ``embedding`` results (same descriptions, same labels)."""
    return [
        a
        if a.empty
        else Scored(product_of_experts(a.probabilities, b.probabilities), a.sentences, empty=False)
        for a, b in zip(language, embedding, strict=True)
    ]
