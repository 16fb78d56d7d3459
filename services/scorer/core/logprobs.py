"""What every language-model runtime shares, without torch: the result type, the strategies, softmax.

:mod:`~services.scorer.core.scoring` (torch) and :mod:`~services.scorer.core.tree` (numpy, for
onnxruntime) both return :class:`SentenceLogProbs`; the settings and the scoring modes import
from here so that a scorer on onnxruntime never imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class SentenceLogProbs:
    """Summed log-probabilities (natural log) of a request's sentences.

    Arrays of shape (F, L) unless noted: ``label_logprob`` = log P(label tokens | prefix);
    ``prefix_logprob`` (F,) = sum over prefix tokens 2..P of log P(token | earlier tokens);
    ``prefix_tokens`` (F,) and ``label_tokens`` (L,) are token counts.
    """

    label_logprob: npt.NDArray[np.float64]
    prefix_logprob: npt.NDArray[np.float64]
    prefix_tokens: npt.NDArray[np.int64]
    label_tokens: npt.NDArray[np.int64]

    def sentence_mean_logprob(self) -> npt.NDArray[np.float64]:
        """Minus the mean token cross-entropy of each whole sentence (the thesis's score), (F, L).

        Like ``model(ids, labels=ids).loss``: the first token is not predicted, so the
        mean runs over P - 1 + C tokens.
        """
        total = self.prefix_logprob[:, None] + self.label_logprob
        count = (self.prefix_tokens[:, None] - 1) + self.label_tokens[None, :]
        mean: npt.NDArray[np.float64] = total / np.maximum(count, 1)
        return mean


class Strategy(StrEnum):
    TREE = "tree"
    """One forward pass: each frontier's row holds its prefix then every label's tokens; a 4-D
    attention mask lets each label attend to the prefix and to itself only."""
    KV_CACHE = "kv-cache"
    """Two passes: the prefixes, then the labels on the prefix key/value cache repeated L times."""


def tokenize(tokenizer: Any, text: str) -> list[int]:
    """Token ids of ``text`` without special tokens (a transformers tokenizer, or
    :class:`~services.scorer.core.onnx_models.TokenizerFile`)."""
    ids: list[int] = tokenizer(text, add_special_tokens=False)["input_ids"]
    return ids


def softmax(logits: npt.NDArray[np.float64], axis: int = -1) -> npt.NDArray[np.float64]:
    shifted = logits - logits.max(axis=axis, keepdims=True)
    e = np.exp(shifted)
    out: npt.NDArray[np.float64] = e / e.sum(axis=axis, keepdims=True)
    return out


def check_ids(prefix_ids: Any, label_ids: Any) -> None:
    if not prefix_ids or not label_ids:
        raise ValueError("need at least one prefix and one label")
    if any(len(p) == 0 for p in prefix_ids) or any(len(c) == 0 for c in label_ids):
        raise ValueError("prefixes and labels must have at least one token")
