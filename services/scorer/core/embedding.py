"""A sentence encoder for mean-pooled, normalised models (all-MiniLM-L6-v2) on plain transformers.

Equivalent to sentence-transformers' Transformer -> Pooling(mean) -> Normalize for such a
model folder (a slow test compares them), without importing sentence-transformers, which
costs about 4 s of the service's start.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

MEAN_POOLED_MODULES = [
    "sentence_transformers.models.Transformer",
    "sentence_transformers.models.Pooling",
    "sentence_transformers.models.Normalize",
]


def is_mean_pooled(folder: Path) -> bool:
    """True for a sentence-transformers folder this encoder reproduces exactly."""
    try:
        modules = [m["type"] for m in json.loads((folder / "modules.json").read_text())]
        pooling = json.loads((folder / "1_Pooling" / "config.json").read_text())
    except (OSError, ValueError, KeyError, TypeError):
        return False
    only_mean = pooling.get("pooling_mode_mean_tokens") and not any(
        pooling.get(k)
        for k in ("pooling_mode_cls_token", "pooling_mode_max_tokens", "pooling_mode_mean_sqrt_len_tokens")
    )
    return modules == MEAN_POOLED_MODULES and bool(only_mean)


class MeanPoolingEncoder:
    """``encode(texts, normalize_embeddings=True)`` -> (N, D) float32, like SentenceTransformer.encode."""

    def __init__(self, folder: Path, offline: bool = True, device: str = "cpu") -> None:
        from transformers import AutoModel, AutoTokenizer

        self.tokenizer: Any = AutoTokenizer.from_pretrained(str(folder), local_files_only=offline)
        self.model: Any = AutoModel.from_pretrained(str(folder), local_files_only=offline)
        self.model.to(device)
        self.model.eval()
        self.device = device
        config = json.loads((folder / "sentence_bert_config.json").read_text())
        self.max_tokens = int(config.get("max_seq_length", 256))

    def encode(self, texts: list[str], normalize_embeddings: bool = True) -> npt.NDArray[np.float32]:
        import torch  # here, not at import: the onnx runtime's scorer shares is_mean_pooled

        with torch.inference_mode():
            return self._encode(torch, texts, normalize_embeddings)

    def _encode(self, torch: Any, texts: list[str], normalize_embeddings: bool) -> npt.NDArray[np.float32]:
        batch = self.tokenizer(
            texts, padding=True, truncation=True, max_length=self.max_tokens, return_tensors="pt"
        ).to(self.device)
        hidden = self.model(**batch).last_hidden_state  # (N, T, D)
        mask = batch["attention_mask"][..., None].to(hidden.dtype)
        pooled = (hidden * mask).sum(1) / mask.sum(1).clamp(min=1e-9)
        if normalize_embeddings:
            pooled = torch.nn.functional.normalize(pooled, p=2, dim=1)
        out: npt.NDArray[np.float32] = pooled.float().cpu().numpy()
        return out
