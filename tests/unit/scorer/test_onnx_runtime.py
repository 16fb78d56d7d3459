"""The scorer on onnxruntime: the same numbers as torch, and a process that never imports torch.

Tiny random models (a GPT-2 and a mean-pooled BERT, built by the tests) are exported to ONNX
the way the packaged ones are; benchmarks/bench_scorer_onnx.py compares the packaged models.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.scorer import ScoreMode
from services.scorer.core.descriptions import describe_words, sentence_parts
from services.scorer.core.logprobs import Strategy, tokenize
from services.scorer.core.onnx_export import ModelKind, Precision, cached_path, export
from services.scorer.core.onnx_models import OnnxCausalLM, OnnxMeanPoolingEncoder, TokenizerFile
from services.scorer.models import LoadState, Models
from services.scorer.runtime import Runtime, resolve_runtime
from services.scorer.settings import ScorerSettings
from tests.unit.scorer.tiny_encoder import build_tiny_encoder

ROOT = Path(__file__).resolve().parents[3]
LABELS = ["bed", "toilet", "tv", "chair"]
CONTEXTS = [["bed", "lamp"], ["sink", "towel", "toilet"], ["couch", "tv", "potted plant", "chair"]]


@pytest.fixture(scope="module")
def onnx_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("onnx-cache")


@pytest.fixture(scope="module")
def tiny_encoder_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_tiny_encoder(tmp_path_factory.mktemp("tiny-encoder"))


@pytest.fixture(scope="module")
def tiny_gpt2_onnx(tiny_gpt2_dir: Path, onnx_cache: Path) -> Path:
    return export(tiny_gpt2_dir, ModelKind.CAUSAL_LM, Precision.FLOAT32, onnx_cache)


def _ids(tokenizer: object) -> tuple[list[list[int]], list[list[int]]]:
    prefixes = [tokenize(tokenizer, sentence_parts(c, "")[0]) for c in CONTEXTS]
    labels = [tokenize(tokenizer, sentence_parts([], x)[1]) for x in LABELS]
    return prefixes, labels


def test_tokenizer_file_gives_the_ids_of_transformers(tiny_gpt2_dir: Path) -> None:
    from transformers import AutoTokenizer

    theirs = AutoTokenizer.from_pretrained(str(tiny_gpt2_dir))
    ours = TokenizerFile(tiny_gpt2_dir)
    for text in [sentence_parts(c, x)[0] + sentence_parts(c, x)[1] for c in CONTEXTS for x in LABELS]:
        assert tokenize(ours, text) == tokenize(theirs, text)
    assert ours.eos_token_id == theirs.eos_token_id


@pytest.mark.parametrize("need_prefix", [True, False])
def test_onnx_tree_equals_torch(tiny_gpt2_dir: Path, tiny_gpt2_onnx: Path, need_prefix: bool) -> None:
    from transformers import AutoModelForCausalLM

    from services.scorer.core.scoring import score_continuations

    model = AutoModelForCausalLM.from_pretrained(str(tiny_gpt2_dir), attn_implementation="eager").eval()
    prefixes, labels = _ids(TokenizerFile(tiny_gpt2_dir))
    want = score_continuations(model, prefixes, labels, need_prefix=need_prefix)
    got = OnnxCausalLM(tiny_gpt2_onnx).score_continuations(prefixes, labels, need_prefix=need_prefix)
    assert np.abs(want.label_logprob).max() > 1.0  # sharpened weights: the comparison compares numbers
    np.testing.assert_allclose(got.label_logprob, want.label_logprob, atol=1e-4)
    if need_prefix:
        np.testing.assert_allclose(got.prefix_logprob, want.prefix_logprob, atol=1e-4)
        np.testing.assert_allclose(got.sentence_mean_logprob(), want.sentence_mean_logprob(), atol=1e-5)
    else:
        assert np.isnan(got.prefix_logprob).all()


def test_tied_embedding_is_stored_once(tiny_gpt2_dir: Path, tiny_gpt2_onnx: Path) -> None:
    import onnx
    from transformers import AutoConfig

    vocab = AutoConfig.from_pretrained(str(tiny_gpt2_dir)).vocab_size
    graph = onnx.load(str(tiny_gpt2_onnx)).graph
    tables = [i.name for i in graph.initializer if vocab in i.dims and len(i.dims) == 2]
    assert len(tables) == 1  # the projection's (D, V) matrix, read by the embedding's Gather too
    assert any(n.op_type == "Gather" and n.input[0] == tables[0] for n in graph.node)
    # and without prepacking the session gives the same numbers (test_onnx_tree_equals_torch: with)
    prefixes, labels = _ids(TokenizerFile(tiny_gpt2_dir))
    packed = OnnxCausalLM(tiny_gpt2_onnx).score_continuations(prefixes, labels)
    unpacked = OnnxCausalLM(tiny_gpt2_onnx, prepack=False).score_continuations(prefixes, labels)
    np.testing.assert_allclose(unpacked.label_logprob, packed.label_logprob, atol=1e-5)


def test_int8_weights_keep_the_scores(tiny_gpt2_dir: Path, tiny_gpt2_onnx: Path, onnx_cache: Path) -> None:
    import onnx

    path = export(tiny_gpt2_dir, ModelKind.CAUSAL_LM, Precision.INT8_WEIGHTS, onnx_cache)
    assert any(n.op_type == "MatMulNBits" for n in onnx.load(str(path)).graph.node)
    prefixes, labels = _ids(TokenizerFile(tiny_gpt2_dir))
    full = OnnxCausalLM(tiny_gpt2_onnx).score_continuations(prefixes, labels)
    quantised = OnnxCausalLM(path).score_continuations(prefixes, labels)
    assert np.abs(full.label_logprob).max() > 10  # log-probabilities far from uniform
    np.testing.assert_allclose(quantised.label_logprob, full.label_logprob, atol=0.2)
    assert (quantised.label_logprob.argmax(1) == full.label_logprob.argmax(1)).all()


def test_onnx_runs_the_tree_strategy_only(tiny_gpt2_onnx: Path) -> None:
    with pytest.raises(ValueError, match="tree"):
        OnnxCausalLM(tiny_gpt2_onnx).score_continuations([[1]], [[2]], strategy=Strategy.KV_CACHE)


def test_onnx_encoder_equals_transformers(tiny_encoder_dir: Path, onnx_cache: Path) -> None:
    from services.scorer.core.embedding import MeanPoolingEncoder

    path = export(tiny_encoder_dir, ModelKind.ENCODER, Precision.FLOAT32, onnx_cache)
    texts = ["A room containing bed and lamp.", "A room containing sink, towel, toilet, and tv.", "tv"]
    want = MeanPoolingEncoder(tiny_encoder_dir).encode(texts)
    got = OnnxMeanPoolingEncoder(tiny_encoder_dir, path).encode(texts)
    assert got.shape == want.shape == (3, 32)
    np.testing.assert_allclose(got, want, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-6)


def test_export_is_keyed_by_the_weights_content(
    tiny_gpt2_dir: Path, onnx_cache: Path, tmp_path: Path
) -> None:
    first = cached_path(tiny_gpt2_dir, ModelKind.CAUSAL_LM, Precision.FLOAT32, onnx_cache)
    copy = tmp_path / "copy"
    copy.mkdir()
    for file in tiny_gpt2_dir.iterdir():
        (copy / file.name).write_bytes(file.read_bytes())
    assert cached_path(copy, ModelKind.CAUSAL_LM, Precision.FLOAT32, onnx_cache) == first
    weights = copy / "model.safetensors"
    weights.write_bytes(weights.read_bytes() + b" ")
    assert cached_path(copy, ModelKind.CAUSAL_LM, Precision.FLOAT32, onnx_cache) != first
    assert cached_path(copy, ModelKind.CAUSAL_LM, Precision.INT8, onnx_cache) != first


def test_auto_runtime_is_onnx_on_cpu_with_the_tree_strategy() -> None:
    assert resolve_runtime(Runtime.AUTO, "cpu", Strategy.TREE) == Runtime.ONNX
    assert resolve_runtime(Runtime.AUTO, "cuda:0", Strategy.TREE) == Runtime.TORCH
    assert resolve_runtime(Runtime.AUTO, "cpu", Strategy.KV_CACHE) == Runtime.TORCH
    assert resolve_runtime(Runtime.TORCH, "cpu", Strategy.TREE) == Runtime.TORCH


def test_onnx_where_it_cannot_run_is_a_load_failure_with_the_reason(
    tiny_gpt2_dir: Path, tmp_path: Path
) -> None:
    settings = ScorerSettings(
        model=str(tiny_gpt2_dir), model_cache_dir=tmp_path, embedding_model="", runtime=Runtime.ONNX,
        strategy=Strategy.KV_CACHE, load_in_background=False,
    )
    models = Models(settings)
    models.load()
    assert models.state == LoadState.FAILED
    assert "tree strategy only" in models.reason
    assert models.info()["runtime"] == "onnx"


_CHILD = """
import json, sys
from pathlib import Path
from objnav.contracts.scorer import ScoreMode
from services.scorer.core.descriptions import describe_words
from services.scorer.core.modes import ensemble
from services.scorer.models import Models
from services.scorer.settings import ScorerSettings
settings = ScorerSettings(**json.loads(sys.argv[1]))
models = Models(settings)
models.load()
descriptions = [describe_words(c) for c in json.loads(sys.argv[2])]
labels = json.loads(sys.argv[3])
out = {}
language, embedding = models.language, models.embedding
for mode in ("thesis", "label", "label-calibrated"):
    out[mode] = [s.probabilities.tolist() for s in language.score(descriptions, labels, ScoreMode(mode))]
out["ensemble"] = [s.probabilities.tolist() for s in ensemble(
    language.score(descriptions, labels, ScoreMode.LABEL), embedding.score(descriptions, labels))]
print(json.dumps({"scores": out, "info": models.info(), "state": str(models.state), "reason": models.reason,
                  "torch": "torch" in sys.modules, "transformers": "transformers" in sys.modules}))
"""


def _score_in_fresh_process(settings: dict[str, object]) -> dict[str, object]:
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps(settings), json.dumps(CONTEXTS), json.dumps(LABELS)],
        cwd=str(ROOT), env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}, capture_output=True,
        text=True, timeout=240, check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


@pytest.mark.slow
def test_scoring_on_onnx_never_imports_torch_and_gives_torchs_scores(
    tiny_gpt2_dir: Path, tiny_encoder_dir: Path, tmp_path: Path
) -> None:
    common = {
        "model": str(tiny_gpt2_dir), "embedding_model": str(tiny_encoder_dir), "dtype": "float32",
        "model_cache_dir": str(tmp_path / "models"), "load_in_background": False,
    }
    onnx = _score_in_fresh_process({**common, "runtime": "onnx", "onnx_precision": "float32"})
    assert onnx["state"] == "ready", onnx["reason"]
    assert onnx["torch"] is False and onnx["transformers"] is False
    info = onnx["info"]
    assert isinstance(info, dict) and info["runtime"] == "onnx" and info["source"].startswith("onnx float32")
    again = _score_in_fresh_process({**common, "runtime": "onnx", "onnx_precision": "float32"})  # cached
    assert "cached export" in again["info"]["source"]  # type: ignore[index]
    torch_run = _score_in_fresh_process({**common, "runtime": "torch"})
    assert torch_run["torch"] is True
    for mode in (ScoreMode.THESIS, ScoreMode.LABEL, ScoreMode.LABEL_CALIBRATED, ScoreMode.ENSEMBLE):
        got = np.asarray(onnx["scores"][mode])  # type: ignore[index]
        want = np.asarray(torch_run["scores"][mode])  # type: ignore[index]
        assert got.shape == (len(CONTEXTS), len(LABELS))
        np.testing.assert_allclose(got, want, atol=1e-4)
        assert (got.argmax(1) == want.argmax(1)).all()
    assert describe_words(["bed"]).context  # the contexts scored were not empty
