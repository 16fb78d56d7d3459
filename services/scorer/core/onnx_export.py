"""Export the scorer's models to ONNX once, in a child process with torch; cached by weights' sha256.

The serving process then runs them on onnxruntime (:mod:`services.scorer.core.onnx_models`)
and never imports torch or transformers (about 0.5 GB of a process with this venv's CUDA torch).

* the causal LM: inputs ``input_ids`` (F, W) int64, ``attention_mask`` (F, 1, W, W) float32
  additive, ``position_ids`` (F, W) int64, ``keep_positions`` (K,) int64; output ``logits``
  (F, K, V) float32 (the ``tree`` strategy's one forward pass, :mod:`services.scorer.core.tree`);
  no key/value cache.
* the mean-pooled sentence encoder: ``input_ids``, ``attention_mask``, ``token_type_ids`` (N, T)
  int64 -> ``last_hidden_state`` (N, T, D) float32.

Quantised variants (:class:`Precision`) are made from the float32 export by onnxruntime's tools.
"""

from __future__ import annotations

import logging
import os
import sys
import tempfile
from enum import StrEnum
from pathlib import Path

from objnav.child import run_module
from objnav.files import file_sha256

log = logging.getLogger("objnav.scorer.onnx")
EXPORT_TIMEOUT_S = 900.0
EXPORT_FORMAT = 2
"""Part of the cache key: bump when the exported graph's inputs or outputs change."""
OPSET = 17
WEIGHT_FILES = ("model.safetensors", "pytorch_model.bin")


class ModelKind(StrEnum):
    CAUSAL_LM = "causal-lm"
    ENCODER = "encoder"


class Precision(StrEnum):
    FLOAT32 = "float32"
    INT8 = "int8"
    """MatMul weights and activations in int8 (onnxruntime's dynamic quantisation)."""
    INT8_WEIGHTS = "int8-weights"
    """MatMul weights stored in int8 (blocks of 32, symmetric; ``MatMulNBits``), computed in float32."""


def weights_file(folder: Path) -> Path:
    for name in WEIGHT_FILES:
        if (Path(folder) / name).is_file():
            return Path(folder) / name
    raise FileNotFoundError(f"no {' or '.join(WEIGHT_FILES)} in {folder}")


def cached_path(folder: Path, kind: ModelKind, precision: Precision, cache_dir: Path) -> Path:
    """Where the export of ``folder``'s weights lives: named by their sha256 and the export format."""
    digest = file_sha256(weights_file(folder))[:16]
    return Path(cache_dir).expanduser() / f"{kind}-{digest}-v{EXPORT_FORMAT}-{precision}.onnx"


def _export_causal_lm(folder: Path, out: Path) -> None:
    import torch
    from transformers import AutoModelForCausalLM

    from services.scorer.core.tree import build_batch

    # eager attention, as the torch runtime: a masked-out pad row never produces NaN
    model = AutoModelForCausalLM.from_pretrained(
        str(folder), dtype=torch.float32, attn_implementation="eager", local_files_only=True
    )
    model.eval()  # type: ignore[no-untyped-call]

    class Tree(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.lm = model

        def forward(self, input_ids, attention_mask, position_ids, keep_positions):  # type: ignore[no-untyped-def]
            return self.lm(
                input_ids=input_ids,
                attention_mask=attention_mask,
                position_ids=position_ids,
                logits_to_keep=keep_positions,
                use_cache=False,
            ).logits

    batch = build_batch([[1, 2, 3], [4, 5]], [[6, 7], [8]], pad_id=0, need_prefix=True)
    example = tuple(
        torch.from_numpy(a.copy())
        for a in (batch.input_ids, batch.attention_mask, batch.position_ids, batch.keep_positions)
    )
    with torch.inference_mode():
        torch.onnx.export(
            Tree().eval(),
            example,
            str(out),
            input_names=["input_ids", "attention_mask", "position_ids", "keep_positions"],
            output_names=["logits"],
            dynamic_axes={
                "input_ids": {0: "batch", 1: "width"},
                "attention_mask": {0: "batch", 2: "width", 3: "width"},
                "position_ids": {0: "batch", 1: "width"},
                "keep_positions": {0: "kept"},
                "logits": {0: "batch", 1: "kept"},
            },
            opset_version=OPSET,
            dynamo=False,
        )
    share_tied_embedding(out)


def share_tied_embedding(path: Path) -> bool:
    """Let the token embedding's Gather read the output projection's weights when they are the
    same matrix transposed (tied weights: the export writes both, 113 MB each for SmolLM2-135M).
    ``Gather(E, ids)`` becomes ``Transpose(Gather(E^T, ids, axis=1), [1, 2, 0])``; True if done."""
    import numpy as np
    import onnx
    from onnx import helper, numpy_helper

    model = onnx.load(str(path))
    graph = model.graph
    weights = {i.name: i for i in graph.initializer if len(i.dims) == 2}
    projections = [n.input[1] for n in graph.node if n.op_type == "MatMul" and n.input[1] in weights]
    for node in graph.node:
        if node.op_type != "Gather" or node.input[0] not in weights or node.attribute:
            continue
        table = numpy_helper.to_array(weights[node.input[0]])
        for name in projections:
            other = weights[name]
            if list(other.dims) != list(table.shape[::-1]):
                continue
            if not np.array_equal(numpy_helper.to_array(other), table.T):
                continue
            by_column = f"{node.output[0]}/by_column"
            index = list(graph.node).index(node)
            graph.node.remove(node)
            transpose = helper.make_node("Transpose", [by_column], list(node.output), perm=[1, 2, 0])
            graph.node.insert(index, transpose)
            graph.node.insert(index, helper.make_node("Gather", [name, node.input[1]], [by_column], axis=1))
            graph.initializer.remove(weights[node.input[0]])
            onnx.save(model, str(path))
            return True
    return False


def _export_encoder(folder: Path, out: Path) -> None:
    import torch
    from transformers import AutoModel

    model = AutoModel.from_pretrained(str(folder), local_files_only=True).eval()

    class Encoder(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.encoder = model

        def forward(self, input_ids, attention_mask, token_type_ids):  # type: ignore[no-untyped-def]
            return self.encoder(
                input_ids=input_ids, attention_mask=attention_mask, token_type_ids=token_type_ids
            ).last_hidden_state

    ids = torch.tensor([[1, 2, 3, 0], [1, 2, 4, 3]])  # any ids of any vocabulary: the shapes matter
    example = (ids, (ids != 0).long(), torch.zeros_like(ids))
    axes = {0: "batch", 1: "tokens"}
    with torch.inference_mode():
        torch.onnx.export(
            Encoder().eval(),
            example,
            str(out),
            input_names=["input_ids", "attention_mask", "token_type_ids"],
            output_names=["last_hidden_state"],
            dynamic_axes={"input_ids": axes, "attention_mask": axes, "token_type_ids": axes,
                          "last_hidden_state": axes},
            opset_version=OPSET,
            dynamo=False,
        )


WEIGHT_BLOCK = 32
"""Weights per int8 scale of ``int8-weights``."""


def _quantize(source: Path, out: Path, precision: Precision) -> None:
    if precision == Precision.INT8:
        from onnxruntime.quantization import QuantType, quantize_dynamic

        quantize_dynamic(str(source), str(out), weight_type=QuantType.QInt8, op_types_to_quantize=["MatMul"])
        return
    from onnxruntime.quantization.matmul_nbits_quantizer import MatMulNBitsQuantizer

    # MatMul only: quantising Gather too moves the graph to opset 21, which this export is not.
    quantizer = MatMulNBitsQuantizer(
        str(source), bits=8, block_size=WEIGHT_BLOCK, is_symmetric=True, op_types_to_quantize=("MatMul",)
    )
    quantizer.process()
    quantizer.model.save_model_to_file(str(out), use_external_data_format=False)


def export(folder: Path, kind: ModelKind, precision: Precision, cache_dir: Path) -> Path:
    """Make the cached export now (in this process: torch is imported); returns its path."""
    out = cached_path(folder, kind, precision, cache_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".export-") as scratch:
        if precision != Precision.FLOAT32:
            source = cached_path(folder, kind, Precision.FLOAT32, cache_dir)
            if not source.is_file():
                source = export(folder, kind, Precision.FLOAT32, cache_dir)
            staged = Path(scratch) / out.name
            _quantize(source, staged, precision)
        else:
            staged = Path(scratch) / out.name
            (_export_causal_lm if kind == ModelKind.CAUSAL_LM else _export_encoder)(Path(folder), staged)
        os.replace(staged, out)  # atomic: a concurrent reader sees no file or the whole file
    return out


def export_in_child(
    folder: Path, kind: ModelKind, precision: Precision, cache_dir: Path, timeout_s: float = EXPORT_TIMEOUT_S
) -> Path:
    """:func:`export` in a child process, so torch never enters the serving process. Raises
    OSError with the child's last lines when it fails."""
    out = cached_path(folder, kind, precision, cache_dir)
    log.info("scorer: exporting %s (%s, %s) to %s in a child process", folder, kind, precision, out)
    run_module(
        "services.scorer.core.onnx_export",
        [Path(folder).resolve(), kind, precision, Path(cache_dir).expanduser().resolve()],
        what=f"the ONNX export of {folder}",
        timeout_s=timeout_s,
        produced=out.is_file,
        error=OSError,
    )
    return out


def cached_export(folder: Path, kind: ModelKind, precision: Precision, cache_dir: Path) -> Path:
    """The export of ``folder`` (made once, in a child process, when missing)."""
    out = cached_path(folder, kind, precision, cache_dir)
    return out if out.is_file() else export_in_child(folder, kind, precision, cache_dir)


if __name__ == "__main__":  # python -m services.scorer.core.onnx_export FOLDER KIND PRECISION CACHE_DIR
    logging.basicConfig(level=logging.INFO)
    export(Path(sys.argv[1]), ModelKind(sys.argv[2]), Precision(sys.argv[3]), Path(sys.argv[4]))
