"""The scorer's models on onnxruntime, numpy and the ``tokenizers`` library: no torch, no transformers.

:class:`OnnxCausalLM` runs the ``tree`` strategy (:mod:`services.scorer.core.tree`) on an
export made by :mod:`services.scorer.core.onnx_export`; :class:`TokenizerFile` reads the model
folder's ``tokenizer.json`` and gives the ids a transformers fast tokenizer gives;
:class:`OnnxMeanPoolingEncoder` is :class:`~services.scorer.core.embedding.MeanPoolingEncoder`
on onnxruntime.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from services.scorer.core.logprobs import SentenceLogProbs, Strategy
from services.scorer.core.tree import TreeBatch, score_tree


def session(path: Path, threads: int = 0, prepack: bool = True) -> Any:
    """An onnxruntime CPU session; ``threads`` intra-op threads (0: onnxruntime's default).

    ``prepack=False`` keeps MatMul weights as they are in the file: a float32 export whose
    projection shares its weights with the token embedding (``onnx_export.share_tied_embedding``)
    would otherwise hold them twice, the packed copy beside the one the embedding reads (108 MB
    for SmolLM2-135M, for about 5% more time per request).
    """
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = threads
    if not prepack:
        options.add_session_config_entry("session.disable_prepacking", "1")
    # Request shapes vary (contexts, labels): an arena sized for the largest would stay for life.
    options.enable_cpu_mem_arena = False
    # No busy-waiting threads after a request: the scorer shares the CPU with every other service.
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return onnxruntime.InferenceSession(str(path), sess_options=options, providers=["CPUExecutionProvider"])


def _special_token(folder: Path, name: str) -> str | None:
    for file in ("tokenizer_config.json", "special_tokens_map.json"):
        try:
            value = json.loads((folder / file).read_text()).get(name)
        except (OSError, ValueError):
            continue
        if isinstance(value, dict):
            value = value.get("content")
        if isinstance(value, str):
            return value
    return None


class TokenizerFile:
    """A folder's ``tokenizer.json``, called like a transformers tokenizer for one text."""

    def __init__(self, folder: Path) -> None:
        from tokenizers import Tokenizer

        self.folder = Path(folder)
        self.tokenizer = Tokenizer.from_file(str(self.folder / "tokenizer.json"))
        self.pad_token_id = self._id("pad_token")
        self.eos_token_id = self._id("eos_token")

    def _id(self, name: str) -> int | None:
        token = _special_token(self.folder, name)
        return None if token is None else self.tokenizer.token_to_id(token)

    def __call__(self, text: str, add_special_tokens: bool = False) -> dict[str, list[int]]:
        return {"input_ids": list(self.tokenizer.encode(text, add_special_tokens=add_special_tokens).ids)}


class OnnxCausalLM:
    """A causal LM export; ``score_continuations`` is
    :func:`services.scorer.core.scoring.score_continuations` (tree strategy) on onnxruntime."""

    def __init__(self, path: Path, threads: int = 0, prepack: bool = True) -> None:
        self.path = Path(path)
        self.session = session(self.path, threads, prepack)

    def logits(self, batch: TreeBatch) -> npt.NDArray[np.float32]:
        (out,) = self.session.run(
            ["logits"],
            {
                "input_ids": batch.input_ids,
                "attention_mask": batch.attention_mask,
                "position_ids": batch.position_ids,
                "keep_positions": batch.keep_positions,
            },
        )
        logits: npt.NDArray[np.float32] = out
        return logits

    def score_continuations(
        self,
        prefix_ids: Sequence[Sequence[int]],
        label_ids: Sequence[Sequence[int]],
        *,
        pad_id: int = 0,
        strategy: Strategy = Strategy.TREE,
        need_prefix: bool = True,
    ) -> SentenceLogProbs:
        if strategy != Strategy.TREE:
            raise ValueError(f"the onnx runtime runs the {Strategy.TREE} strategy only, not {strategy}")
        return score_tree(self.logits, prefix_ids, label_ids, pad_id=pad_id, need_prefix=need_prefix)


class OnnxMeanPoolingEncoder:
    """``encode(texts, normalize_embeddings=True)`` -> (N, D) float32, like SentenceTransformer.encode
    for a mean-pooled model folder (all-MiniLM-L6-v2)."""

    def __init__(self, folder: Path, path: Path, threads: int = 0) -> None:
        from tokenizers import Tokenizer

        folder = Path(folder)
        config = json.loads((folder / "sentence_bert_config.json").read_text())
        self.max_tokens = int(config.get("max_seq_length", 256))
        self.tokenizer = Tokenizer.from_file(str(folder / "tokenizer.json"))
        self.tokenizer.enable_truncation(max_length=self.max_tokens)
        pad = _special_token(folder, "pad_token") or "[PAD]"
        pad_id = self.tokenizer.token_to_id(pad)
        self.tokenizer.enable_padding(pad_id=0 if pad_id is None else pad_id, pad_token=pad)
        self.session = session(Path(path), threads)

    def encode(self, texts: list[str], normalize_embeddings: bool = True) -> npt.NDArray[np.float32]:
        encoded = self.tokenizer.encode_batch(list(texts))
        ids = np.asarray([e.ids for e in encoded], dtype=np.int64)
        mask = np.asarray([e.attention_mask for e in encoded], dtype=np.int64)
        types = np.asarray([e.type_ids for e in encoded], dtype=np.int64)
        (hidden,) = self.session.run(
            ["last_hidden_state"], {"input_ids": ids, "attention_mask": mask, "token_type_ids": types}
        )
        weights = mask[..., None].astype(np.float32)
        pooled = (hidden * weights).sum(1) / np.maximum(weights.sum(1), 1e-9)
        if normalize_embeddings:
            pooled = pooled / np.maximum(np.linalg.norm(pooled, axis=1, keepdims=True), 1e-12)
        out: npt.NDArray[np.float32] = pooled.astype(np.float32)
        return out
