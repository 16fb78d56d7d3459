"""The ``tree`` strategy in numpy: one batch per request for a causal LM exported to ONNX.

The same computation as :func:`services.scorer.core.scoring.score_continuations` with
``Strategy.TREE`` (torch), built and read back with numpy: each frontier's row holds its
left-padded prefix, then every label's tokens but the last; a 4-D additive attention mask
lets a label's tokens see the prefix and their own earlier tokens only; only the positions
that predict a scored token go through the vocabulary projection (``keep_positions``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from services.scorer.core.logprobs import SentenceLogProbs, check_ids

MASKED = np.finfo(np.float32).min
"""Additive mask of a key a query may not attend to (what the torch path uses in float32)."""

LogitsFn = Callable[["TreeBatch"], npt.NDArray[np.float32]]
"""Runs the model on a batch: (F, len(keep_positions), V) float32 logits."""


@dataclass(frozen=True)
class TreeBatch:
    """The model's inputs: ``input_ids`` (F, W) int64, ``attention_mask`` (F, 1, W, W) float32
    (0 = attend, :data:`MASKED` = not), ``position_ids`` (F, W) int64, ``keep_positions`` (K,)
    int64; and what reading the logits back needs."""

    input_ids: npt.NDArray[np.int64]
    attention_mask: npt.NDArray[np.float32]
    position_ids: npt.NDArray[np.int64]
    keep_positions: npt.NDArray[np.int64]
    prefix_mask: npt.NDArray[np.int64]
    """(F, P) 1 on real prefix tokens."""
    label_starts: npt.NDArray[np.int64]
    """(L + 1,) offsets of each label's input tokens after the prefix."""


Int64s = npt.NDArray[np.int64]


def left_pad(rows: Sequence[Sequence[int]], pad_id: int) -> tuple[Int64s, Int64s]:
    """(ids, mask), both (len(rows), longest row) int64, rows aligned to the right."""
    width = max(len(r) for r in rows)
    ids = np.full((len(rows), width), pad_id, dtype=np.int64)
    mask = np.zeros((len(rows), width), dtype=np.int64)
    for i, row in enumerate(rows):
        if row:
            ids[i, width - len(row) :] = row
            mask[i, width - len(row) :] = 1
    return ids, mask


def build_batch(
    prefix_ids: Sequence[Sequence[int]], label_ids: Sequence[Sequence[int]], pad_id: int, need_prefix: bool
) -> TreeBatch:
    check_ids(prefix_ids, label_ids)
    n_frontiers = len(prefix_ids)
    p_ids, p_mask = left_pad(prefix_ids, pad_id)
    width_p = p_ids.shape[1]
    inputs = [list(c[:-1]) for c in label_ids]  # a label's first token is predicted by the prefix's end
    starts = np.concatenate([[0], np.cumsum([len(s) for s in inputs])]).astype(np.int64)
    width = width_p + int(starts[-1])
    segment = np.asarray([t for s in inputs for t in s], dtype=np.int64)
    ids = np.concatenate([p_ids, np.broadcast_to(segment, (n_frontiers, segment.size))], axis=1)

    allow = np.zeros((n_frontiers, width, width), dtype=bool)
    causal = np.tril(np.ones((width_p, width_p), dtype=bool))
    real = p_mask.astype(bool)
    allow[:, :width_p, :width_p] = causal[None] & real[:, None, :]
    allow[:, np.arange(width_p), np.arange(width_p)] = True  # pads see themselves: no empty rows
    lengths = p_mask.sum(-1)
    positions = np.zeros((n_frontiers, width), dtype=np.int64)
    positions[:, :width_p] = np.clip(np.cumsum(p_mask, axis=-1) - 1, 0, None)
    for j in range(len(label_ids)):
        a, b = width_p + int(starts[j]), width_p + int(starts[j + 1])
        if a == b:
            continue
        allow[:, a:b, :width_p] = real[:, None, :]
        allow[:, a:b, a:b] = np.tril(np.ones((b - a, b - a), dtype=bool))
        positions[:, a:b] = lengths[:, None] + np.arange(b - a)[None, :]
    mask = np.where(allow[:, None], np.float32(0.0), MASKED).astype(np.float32)
    first_kept = 0 if need_prefix else width_p - 1
    return TreeBatch(
        input_ids=ids,
        attention_mask=mask,
        position_ids=positions,
        keep_positions=np.arange(first_kept, width, dtype=np.int64),
        prefix_mask=p_mask,
        label_starts=starts,
    )


def log_normaliser(logits: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """logsumexp over the last axis, in float32 like the torch path."""
    top = logits.max(axis=-1, keepdims=True)
    total = np.log(np.exp(logits - top).sum(axis=-1)) + top[..., 0]
    out: npt.NDArray[np.float32] = total.astype(np.float32)
    return out


def read_back(
    batch: TreeBatch,
    logits: npt.NDArray[np.float32],
    prefix_ids: Sequence[Sequence[int]],
    label_ids: Sequence[Sequence[int]],
    need_prefix: bool,
) -> SentenceLogProbs:
    """``logits`` (F, K, V) at ``batch.keep_positions`` -> the request's log-probabilities."""
    n_frontiers = batch.input_ids.shape[0]
    width_p = batch.prefix_mask.shape[1]
    first_kept = int(batch.keep_positions[0])
    normaliser = log_normaliser(logits)  # (F, K)
    rows = np.arange(n_frontiers)[:, None]

    def token_logp(where: Sequence[int], tokens: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        kept = np.asarray([w - first_kept for w in where], dtype=np.int64)
        tokens = np.broadcast_to(tokens, (n_frontiers, kept.size))
        picked = logits[rows, kept[None, :], tokens]
        return (picked - normaliser[:, kept]).astype(np.float64)

    if need_prefix:
        next_tok = token_logp(range(width_p - 1), batch.input_ids[:, 1:width_p])
        predicted = batch.prefix_mask[:, 1:] * batch.prefix_mask[:, :-1]
        prefix_logprob = (next_tok * predicted).sum(-1)
    else:
        prefix_logprob = np.full(n_frontiers, np.nan)
    label_logprob = np.zeros((n_frontiers, len(label_ids)))
    for j, c in enumerate(label_ids):
        start = width_p + int(batch.label_starts[j])
        where = [width_p - 1] + [start + k for k in range(len(c) - 1)]
        label_logprob[:, j] = token_logp(where, np.asarray(list(c), dtype=np.int64)).sum(-1)
    return SentenceLogProbs(
        label_logprob=label_logprob,
        prefix_logprob=prefix_logprob,
        prefix_tokens=np.array([len(p) for p in prefix_ids], dtype=np.int64),
        label_tokens=np.array([len(c) for c in label_ids], dtype=np.int64),
    )


def score_tree(
    run: LogitsFn,
    prefix_ids: Sequence[Sequence[int]],
    label_ids: Sequence[Sequence[int]],
    *,
    pad_id: int = 0,
    need_prefix: bool = True,
) -> SentenceLogProbs:
    """Log-probabilities of every ``prefix + label`` token sequence in one model run."""
    batch = build_batch(prefix_ids, label_ids, pad_id, need_prefix)
    return read_back(batch, run(batch), prefix_ids, label_ids, need_prefix)
