"""Language-model likelihood of each label for each description, with the context prefix run once.

For frontier f and label l the token sequence is ``prefix_f + label_l`` (the
thesis sentence, see :func:`~services.scorer.core.descriptions.sentence_parts`),
tokenised as the concatenation of the two parts' tokens (no special tokens).

Every prefix is computed once and shared by its L labels, in one of two ways
(:class:`Strategy`):

* ``tree`` (default): one forward pass of F rows, each holding its prefix (left-padded)
  followed by every label's tokens; a 4-D attention mask lets a label's tokens attend
  to the prefix's keys/values and to their own earlier tokens only. On SmolLM2-135M
  (2 CPU cores) 4 frontiers x 6 labels take about half the time of ``kv-cache``: the
  model is memory-bound, so the number of forward passes dominates.
* ``kv-cache``: the F prefixes in one batch, then the F x L label continuations on
  the prefix key/value cache repeated L times.

Both equal scoring every full sentence on its own (``tests/unit/scorer`` checks
it against the naive computation), at a fraction of the cost.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from services.scorer.core.logprobs import SentenceLogProbs, Strategy, check_ids, softmax, tokenize

__all__ = [
    "SentenceLogProbs", "Strategy", "naive_sentence_logprobs", "score_continuations", "softmax", "tokenize"
]


def _left_pad(rows: Sequence[Sequence[int]], pad_id: int) -> tuple[torch.Tensor, torch.Tensor]:
    width = max(len(r) for r in rows)
    ids = torch.full((len(rows), width), pad_id, dtype=torch.long)
    mask = torch.zeros((len(rows), width), dtype=torch.long)
    for i, row in enumerate(rows):
        if row:
            ids[i, width - len(row) :] = torch.tensor(row, dtype=torch.long)
            mask[i, width - len(row) :] = 1
    return ids, mask


def _positions(mask: torch.Tensor) -> torch.Tensor:
    return (mask.cumsum(-1) - 1).clamp(min=0)


def score_continuations(
    model: Any,
    prefix_ids: Sequence[Sequence[int]],
    label_ids: Sequence[Sequence[int]],
    *,
    pad_id: int = 0,
    strategy: Strategy = Strategy.TREE,
    need_prefix: bool = True,
) -> SentenceLogProbs:
    """Log-probabilities of every ``prefix + label`` token sequence, each prefix computed once.

    Parameters
    ----------
    model : a transformers causal LM (GPT-2, Llama, ...) in eval mode.
    prefix_ids : F token lists, each of length >= 1.
    label_ids : L token lists, each of length >= 1.
    pad_id : any valid token id (padded positions are masked out).
    strategy : how the prefix is shared; both give the same numbers (up to float rounding).
    need_prefix : False when only ``label_logprob`` is wanted (the ``label`` modes): the tree
        strategy then projects onto the vocabulary only the positions that predict label
        tokens, and ``prefix_logprob`` is returned as NaN.
    """
    check_ids(prefix_ids, label_ids)
    if strategy == Strategy.TREE:
        return _tree(model, prefix_ids, label_ids, pad_id, need_prefix)
    return _kv_cache(model, prefix_ids, label_ids, pad_id)


def _result(
    label_logprob: torch.Tensor,
    prefix_logprob: torch.Tensor,
    prefix_ids: Sequence[Sequence[int]],
    label_ids: Sequence[Sequence[int]],
) -> SentenceLogProbs:
    return SentenceLogProbs(
        label_logprob=label_logprob.cpu().numpy().astype(np.float64),
        prefix_logprob=prefix_logprob.cpu().numpy().astype(np.float64),
        prefix_tokens=np.array([len(p) for p in prefix_ids], dtype=np.int64),
        label_tokens=np.array([len(c) for c in label_ids], dtype=np.int64),
    )


def _prefix_logprob(logp: torch.Tensor, ids: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Sum of log P(token | earlier) over each left-padded row's real tokens after its first."""
    next_tok = torch.gather(logp[:, :-1], 2, ids[:, 1:, None])[..., 0]
    predicted = mask[:, 1:] * mask[:, :-1]
    return (next_tok * predicted).sum(-1)


@torch.inference_mode()
def _tree(
    model: Any,
    prefix_ids: Sequence[Sequence[int]],
    label_ids: Sequence[Sequence[int]],
    pad_id: int,
    need_prefix: bool = True,
) -> SentenceLogProbs:
    device = next(model.parameters()).device
    dtype = next(model.parameters()).dtype
    n_frontiers, n_labels = len(prefix_ids), len(label_ids)
    p_ids, p_mask = _left_pad(prefix_ids, pad_id)
    width_p = p_ids.shape[1]
    # Label l's inputs are its tokens but the last; its first token is predicted by the prefix's end.
    inputs = [list(c[:-1]) for c in label_ids]
    starts = np.concatenate([[0], np.cumsum([len(s) for s in inputs])]).astype(int)
    width = width_p + int(starts[-1])
    seg_ids = torch.tensor([t for s in inputs for t in s], dtype=torch.long)
    ids = torch.cat([p_ids, seg_ids[None, :].expand(n_frontiers, -1)], dim=1)

    allow = torch.zeros((n_frontiers, width, width), dtype=torch.bool)
    causal = torch.tril(torch.ones((width_p, width_p), dtype=torch.bool))
    allow[:, :width_p, :width_p] = causal[None] & p_mask[:, None, :].bool()
    allow[:, torch.arange(width_p), torch.arange(width_p)] = True  # pads see themselves: no empty rows
    lengths = p_mask.sum(-1)
    positions = torch.zeros((n_frontiers, width), dtype=torch.long)
    positions[:, :width_p] = _positions(p_mask)
    for j in range(n_labels):
        a, b = width_p + int(starts[j]), width_p + int(starts[j + 1])
        if a == b:
            continue
        allow[:, a:b, :width_p] = p_mask[:, None, :].bool()
        allow[:, a:b, a:b] = torch.tril(torch.ones((b - a, b - a), dtype=torch.bool))
        positions[:, a:b] = lengths[:, None] + torch.arange(b - a)[None, :]
    mask = torch.zeros((n_frontiers, 1, width, width), dtype=dtype)
    mask.masked_fill_(~allow[:, None], torch.finfo(dtype).min)

    # Only the positions that predict a scored token go through the vocabulary projection (about
    # a fifth of SmolLM2-135M's work per position): all of them for the thesis's sentence score,
    # else the prefix's last position and the label segments.
    first_kept = 0 if need_prefix else width_p - 1
    keep = torch.arange(first_kept, width)
    out = model(
        input_ids=ids.to(device),
        attention_mask=mask.to(device),
        position_ids=positions.to(device),
        logits_to_keep=keep.to(device),
    )
    # log P(token) = logit - logsumexp(logits): the normaliser once per position (float32), then
    # only the scored tokens' logits; a full log-softmax in float64 cost more than the model's
    # vocabulary projection here.
    logits = out.logits.float().cpu()  # (F, W - first_kept, V)
    normaliser = torch.logsumexp(logits, dim=-1)  # (F, W - first_kept)

    def token_logp(where: Sequence[int], tokens: torch.Tensor) -> torch.Tensor:
        """(F, n) log P(tokens[f, i] at position where[i]); ``tokens`` (F, n) or (n,)."""
        kept = [w - first_kept for w in where]
        tokens = tokens.expand(n_frontiers, len(kept)) if tokens.dim() == 1 else tokens
        picked = torch.gather(logits[:, kept], 2, tokens[..., None])[..., 0]
        return (picked - normaliser[:, kept]).double()

    if need_prefix:
        # token t (t >= 1) of a left-padded prefix row is predicted at position t - 1
        next_tok = token_logp(range(width_p - 1), p_ids[:, 1:])
        prefix_logprob = (next_tok * (p_mask[:, 1:] * p_mask[:, :-1])).sum(-1)
    else:
        prefix_logprob = torch.full((n_frontiers,), float("nan"), dtype=torch.float64)
    label_logprob = torch.zeros((n_frontiers, n_labels), dtype=torch.float64)
    for j, c in enumerate(label_ids):
        # token k of label j (k >= 1) is predicted at the position of its input k - 1
        where = [width_p - 1] + [width_p + int(starts[j]) + k for k in range(len(c) - 1)]
        label_logprob[:, j] = token_logp(where, torch.tensor(list(c))).sum(-1)
    return _result(label_logprob, prefix_logprob, prefix_ids, label_ids)


@torch.inference_mode()
def _kv_cache(
    model: Any, prefix_ids: Sequence[Sequence[int]], label_ids: Sequence[Sequence[int]], pad_id: int
) -> SentenceLogProbs:
    n_frontiers, n_labels = len(prefix_ids), len(label_ids)
    device = next(model.parameters()).device

    # Pass 1: the prefixes.
    p_ids, p_mask = _left_pad(prefix_ids, pad_id)
    p_ids, p_mask = p_ids.to(device), p_mask.to(device)
    out = model(input_ids=p_ids, attention_mask=p_mask, position_ids=_positions(p_mask), use_cache=True)
    logp = torch.log_softmax(out.logits.double(), dim=-1)  # (F, P, V)
    prefix_logprob = _prefix_logprob(logp, p_ids, p_mask)  # (F,)
    last_logp = logp[:, -1]  # (F, V): predicts each label's first token

    first = torch.tensor([c[0] for c in label_ids], device=device)
    label_logprob = last_logp[:, first]  # (F, L)

    # Pass 2: the label tokens after the first, attending to the repeated prefix cache.
    rest_width = max(len(c) for c in label_ids) - 1
    if rest_width > 0:
        c_ids = torch.full((n_labels, rest_width), pad_id, dtype=torch.long)
        c_mask = torch.zeros((n_labels, rest_width), dtype=torch.long)
        targets = torch.full((n_labels, rest_width), pad_id, dtype=torch.long)
        for j, c in enumerate(label_ids):
            k = len(c) - 1
            if k:
                c_ids[j, :k] = torch.tensor(c[:-1])
                c_mask[j, :k] = 1
                targets[j, :k] = torch.tensor(c[1:])
        c_ids, c_mask, targets = c_ids.to(device), c_mask.to(device), targets.to(device)
        cache = out.past_key_values
        cache.batch_repeat_interleave(n_labels)
        ids = c_ids.repeat(n_frontiers, 1)  # row f * L + l
        mask = torch.cat([p_mask.repeat_interleave(n_labels, 0), c_mask.repeat(n_frontiers, 1)], dim=1)
        start = p_mask.sum(-1).repeat_interleave(n_labels, 0)[:, None]
        positions = start + torch.arange(rest_width, device=device)[None, :]
        out2 = model(input_ids=ids, attention_mask=mask, position_ids=positions, cache=cache, use_cache=False)
        logp2 = torch.log_softmax(out2.logits.double(), dim=-1)
        tok = torch.gather(logp2, 2, targets.repeat(n_frontiers, 1)[..., None])[..., 0]
        rest = (tok * c_mask.repeat(n_frontiers, 1)).sum(-1).view(n_frontiers, n_labels)
        label_logprob = label_logprob + rest

    return _result(label_logprob, prefix_logprob, prefix_ids, label_ids)


@torch.inference_mode()
def naive_sentence_logprobs(model: Any, token_ids: Sequence[int]) -> tuple[float, float]:
    """Reference for one whole sentence: (summed log-prob of tokens 2..n, minus HF's mean loss)."""
    device = next(model.parameters()).device
    ids = torch.tensor([list(token_ids)], device=device)
    out = model(input_ids=ids, labels=ids)
    logp = torch.log_softmax(out.logits.double(), dim=-1)
    total = torch.gather(logp[0, :-1], 1, ids[0, 1:, None]).sum()
    return float(total), -float(out.loss)
