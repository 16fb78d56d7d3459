"""The packaged models: SmolLM2-135M (GGUF, converted once then cached) and all-MiniLM-L6-v2.

Slow: the first run on a machine converts the GGUF (about 20 s); later runs load the
cached copy under the default cache dir (~/.cache/objnav/models) in about a second.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from services.scorer.core.descriptions import describe_words, sentence_parts
from services.scorer.core.lm import CONVERTED_MARKER, PACKAGED_SMOLLM2, LoadedModel, load_causal_lm
from services.scorer.core.modes import EmbeddingScorer
from services.scorer.core.scoring import Strategy, naive_sentence_logprobs, score_continuations, tokenize
from services.scorer.models import load_embedding
from services.scorer.settings import PACKAGED_MINILM, ScorerSettings

pytestmark = pytest.mark.slow
LABELS = ["chair", "couch", "potted plant", "bed", "toilet", "tv"]


@pytest.fixture(scope="session")
def smollm2() -> LoadedModel:
    return load_causal_lm(PACKAGED_SMOLLM2, cache_dir=ScorerSettings().model_cache_dir.expanduser())


def test_smollm2_loads_from_its_cached_conversion(smollm2: LoadedModel) -> None:
    from transformers import LlamaForCausalLM

    assert isinstance(smollm2.model, LlamaForCausalLM)
    assert smollm2.source in {"cached conversion", "converted from GGUF"}
    folder = ScorerSettings().model_cache_dir.expanduser()
    assert any((p / CONVERTED_MARKER).is_file() for p in folder.iterdir())
    again = load_causal_lm(PACKAGED_SMOLLM2, cache_dir=folder)
    assert again.source == "cached conversion"


def test_smollm2_shared_prefix_equals_naive(smollm2: LoadedModel) -> None:
    tok = smollm2.tokenizer
    prefixes = [tokenize(tok, sentence_parts(c, "")[0]) for c in (["sink", "toothbrush"], ["laptop"])]
    labels = [tokenize(tok, sentence_parts([], x)[1]) for x in LABELS]
    for strategy in Strategy:
        got = score_continuations(smollm2.model, prefixes, labels, strategy=strategy)
        for f, prefix in enumerate(prefixes):
            prefix_total = naive_sentence_logprobs(smollm2.model, prefix)[0]
            for j, label in enumerate(labels):
                total, minus_mean_loss = naive_sentence_logprobs(smollm2.model, prefix + label)
                assert got.label_logprob[f, j] == pytest.approx(total - prefix_total, abs=2e-3)
                assert got.sentence_mean_logprob()[f, j] == pytest.approx(minus_mean_loss, abs=2e-4)
    # and the model knows a bathroom from a bedroom (label mode)
    bathroom = score_continuations(smollm2.model, prefixes[:1], labels).label_logprob[0]
    assert LABELS[int(np.argmax(bathroom))] == "toilet"


def test_embedding_mode_with_minilm() -> None:
    scorer = EmbeddingScorer(load_embedding(PACKAGED_MINILM, offline=True))
    results = scorer.score([describe_words(["sink", "toothbrush"]), describe_words([])], LABELS)
    assert results[0].probabilities.sum() == pytest.approx(1.0)
    assert LABELS[int(np.argmax(results[0].probabilities))] == "toilet"
    assert results[1].empty
    np.testing.assert_allclose(results[1].probabilities, 1 / 6)
    assert results[0].sentences[4] == "A room containing sink and toothbrush. | A room containing toilet."


def test_ensemble_mode_is_the_product_of_label_and_embedding(tiny_gpt2_dir: Path, tmp_path: Path) -> None:
    from objnav.contracts.scorer import FrontierObjects, ScoreDescriptionsRequest
    from services.scorer.core.modes import product_of_experts
    from services.scorer.local import LocalScorer

    scorer = LocalScorer(ScorerSettings(model=str(tiny_gpt2_dir), model_cache_dir=tmp_path))
    frontiers = [FrontierObjects(id="a", objects=["sink", "toothbrush"]), FrontierObjects(id="b", objects=[])]

    def probs(mode: str) -> list[list[float]]:
        response = scorer.score_descriptions(
            ScoreDescriptionsRequest(goal="toilet", mode=mode, frontiers=frontiers)
        )
        return [list(f.distribution.values()) for f in response.frontiers]

    default = scorer.score_descriptions(ScoreDescriptionsRequest(goal="toilet", frontiers=frontiers))
    assert default.mode == "ensemble" and default.model.endswith("+all-minilm-l6-v2")
    label, embedding, both = probs("label"), probs("embedding"), probs("ensemble")
    np.testing.assert_allclose(both[0], product_of_experts(np.array(label[0]), np.array(embedding[0])))
    np.testing.assert_allclose(both[1], 1 / 6)  # empty stays uniform


def test_mean_pooling_encoder_equals_sentence_transformers() -> None:
    from sentence_transformers import SentenceTransformer

    from services.scorer.core.embedding import MeanPoolingEncoder, is_mean_pooled
    from services.scorer.models import packaged_minilm_path

    folder = packaged_minilm_path()
    assert is_mean_pooled(folder)
    texts = ["A room containing sink and toothbrush.", "A room containing bed.", "A room."]
    ours = MeanPoolingEncoder(folder).encode(texts, normalize_embeddings=True)
    reference = SentenceTransformer(str(folder), device="cpu", local_files_only=True).encode(
        texts, normalize_embeddings=True
    )
    np.testing.assert_allclose(ours, reference, atol=1e-5)


def test_bfloat16_has_its_own_conversion_and_no_float32_copy(tmp_path: Path) -> None:
    """A bfloat16 scorer maps a bfloat16 file: its weights are the file's, in the dtype it runs."""
    loaded = load_causal_lm(PACKAGED_SMOLLM2, cache_dir=tmp_path, dtype="bfloat16")
    assert loaded.source == "converted from GGUF"
    (folder,) = [p for p in tmp_path.iterdir() if (p / CONVERTED_MARKER).is_file()]
    assert folder.name.endswith("-bfloat16")
    assert {p.dtype for p in loaded.model.parameters()} == {torch.bfloat16}
    weights = sum(p.numel() for p in loaded.model.parameters())
    assert (folder / "model.safetensors").stat().st_size < 2.2 * weights  # 2 bytes a weight, not 4
    again = load_causal_lm(PACKAGED_SMOLLM2, cache_dir=tmp_path, dtype="bfloat16")
    assert again.source == "cached conversion"
