"""Which runtime runs the scorer's models: torch (transformers), or onnxruntime on cached exports.

On onnxruntime the serving process imports neither torch nor transformers (this venv's CUDA
torch alone is about 0.5 GB of a process): the models are exported once, in a child process
with torch (:mod:`services.scorer.core.onnx_export`), and scored with onnxruntime, numpy and
``tokenizers`` (:mod:`services.scorer.core.onnx_models`). The scores agree with torch's float32
ones to about 1e-4 in log-probability (benchmarks/bench_scorer_onnx.py). ``auto`` is onnx on a
CPU (onnxruntime's CPU build is what is installed) with the ``tree`` strategy, torch otherwise.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

from services.scorer.core.embedding import is_mean_pooled
from services.scorer.core.lm import (
    CONVERTED_MARKER,
    PACKAGED_SMOLLM2,
    convert_in_child,
    converted_dir,
    packaged_gguf_path,
)
from services.scorer.core.logprobs import Strategy
from services.scorer.core.onnx_export import ModelKind, Precision, cached_export, cached_path

ONNX_FOLDER = "onnx"
"""Subfolder of the model cache that holds the exports."""


class Runtime(StrEnum):
    AUTO = "auto"
    ONNX = "onnx"
    TORCH = "torch"


def onnxruntime_installed() -> bool:
    return importlib.util.find_spec("onnxruntime") is not None


def resolve_runtime(requested: Runtime, device: str, strategy: Strategy) -> Runtime:
    """The runtime for ``device`` (already resolved, e.g. 'cpu'); raises ValueError for an
    explicit onnx request that cannot run."""
    if requested == Runtime.ONNX:
        if device != "cpu":
            raise ValueError(f"the onnx runtime runs on the CPU only (device {device!r} asked)")
        if strategy != Strategy.TREE:
            raise ValueError(f"the onnx runtime runs the {Strategy.TREE} strategy only, not {strategy}")
        return Runtime.ONNX
    if requested == Runtime.TORCH:
        return Runtime.TORCH
    usable = device == "cpu" and strategy == Strategy.TREE and onnxruntime_installed()
    return Runtime.ONNX if usable else Runtime.TORCH


@dataclass
class OnnxLanguageModel:
    model: Any  # OnnxCausalLM
    tokenizer: Any  # TokenizerFile
    source: str


def language_model_folder(name: str, cache_dir: Path) -> tuple[Path, str]:
    """(folder holding the weights and tokenizer.json, how it was found) for a model name.

    The packaged GGUF is converted once (in a child process) into the same cached folder the
    torch runtime loads; a hub name must already be in the local hub cache (never downloaded).
    """
    if name == PACKAGED_SMOLLM2:
        gguf = packaged_gguf_path()
        folder = converted_dir(Path(cache_dir).expanduser(), gguf, "float32")
        if not (folder / CONVERTED_MARKER).is_file():
            convert_in_child(gguf, folder, "float32")
            return folder, "converted from GGUF"
        return folder, "cached conversion"
    path = Path(name).expanduser()
    if path.is_dir():
        return path, "folder"
    from huggingface_hub import snapshot_download

    return Path(snapshot_download(name, local_files_only=True)), "hub cache"


def load_onnx_language(name: str, cache_dir: Path, precision: Precision, threads: int) -> OnnxLanguageModel:
    from services.scorer.core.onnx_models import OnnxCausalLM, TokenizerFile

    folder, found = language_model_folder(name, cache_dir)
    onnx_dir = Path(cache_dir).expanduser() / ONNX_FOLDER
    exported = cached_path(folder, ModelKind.CAUSAL_LM, precision, onnx_dir).is_file()
    path = cached_export(folder, ModelKind.CAUSAL_LM, precision, onnx_dir)
    source = f"onnx {precision}, {'cached export' if exported else 'exported now'} ({found})"
    # float32: the embedding shares the projection's weights (share_tied_embedding), so no packed copy
    model = OnnxCausalLM(path, threads, prepack=precision != Precision.FLOAT32)
    return OnnxLanguageModel(model, TokenizerFile(folder), source)


def load_onnx_embedding(folder: Path, cache_dir: Path, threads: int) -> Any:
    """A mean-pooled sentence-transformers folder on onnxruntime; ValueError for any other kind."""
    from services.scorer.core.onnx_models import OnnxMeanPoolingEncoder

    if not is_mean_pooled(folder):
        raise ValueError(f"{folder} is not a mean-pooled sentence-transformers model")
    onnx_dir = Path(cache_dir).expanduser() / ONNX_FOLDER
    path = cached_export(folder, ModelKind.ENCODER, Precision.FLOAT32, onnx_dir)
    return OnnxMeanPoolingEncoder(folder, path, threads)
