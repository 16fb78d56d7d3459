"""The batched, prefix-sharing scores equal the naive full-sentence computation (tiny random GPT-2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objnav.contracts.scorer import ScoreMode
from services.scorer.core.descriptions import describe_words, sentence_parts
from services.scorer.core.lm import LoadedModel, load_causal_lm
from services.scorer.core.modes import LanguageScorer
from services.scorer.core.scoring import Strategy, naive_sentence_logprobs, score_continuations, tokenize

LABELS = ["chair", "couch", "potted plant", "bed", "toilet", "tv"]
CONTEXTS = [["bed", "lamp", "nightstand"], ["sink"], ["oven", "refrigerator", "microwave", "dining table"]]


@pytest.fixture(scope="module")
def tiny(tiny_gpt2_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> LoadedModel:
    return load_causal_lm(str(tiny_gpt2_dir), cache_dir=tmp_path_factory.mktemp("cache"))


def test_gpt2_folder_loads_as_gpt2_lm_head_model(tiny: LoadedModel) -> None:
    from transformers import GPT2LMHeadModel

    assert isinstance(tiny.model, GPT2LMHeadModel)
    assert tiny.source == "folder"
    assert not tiny.model.training


def test_missing_model_folder_fails_offline(tmp_path: Path) -> None:
    with pytest.raises(OSError):
        load_causal_lm(str(tmp_path / "no-such-model"), cache_dir=tmp_path)


@pytest.mark.parametrize("strategy", list(Strategy))
def test_shared_prefix_equals_naive_full_sentences(tiny: LoadedModel, strategy: Strategy) -> None:
    tok = tiny.tokenizer
    prefixes = [tokenize(tok, sentence_parts(c, "")[0]) for c in CONTEXTS]
    prefixes.append(tokenize(tok, "A"))  # a one-token prefix: nothing of it is predicted
    labels = [tokenize(tok, sentence_parts([], x)[1]) for x in LABELS]
    assert len({len(p) for p in prefixes}) > 1 and len({len(c) for c in labels}) > 1  # padding is exercised
    got = score_continuations(tiny.model, prefixes, labels, strategy=strategy)
    assert got.label_logprob.shape == (len(prefixes), len(labels))
    thesis = got.sentence_mean_logprob()
    for f, prefix in enumerate(prefixes):
        prefix_total = naive_sentence_logprobs(tiny.model, prefix)[0] if len(prefix) > 1 else 0.0
        assert got.prefix_logprob[f] == pytest.approx(prefix_total, abs=1e-4)
        for j, label in enumerate(labels):
            total, minus_mean_loss = naive_sentence_logprobs(tiny.model, prefix + label)
            assert got.label_logprob[f, j] == pytest.approx(total - prefix_total, abs=1e-4)
            assert thesis[f, j] == pytest.approx(minus_mean_loss, abs=1e-5)


def test_strategies_agree(tiny: LoadedModel) -> None:
    tok = tiny.tokenizer
    prefixes = [tokenize(tok, sentence_parts(c, "")[0]) for c in CONTEXTS]
    labels = [tokenize(tok, sentence_parts([], x)[1]) for x in LABELS]
    a = score_continuations(tiny.model, prefixes, labels, strategy=Strategy.TREE)
    b = score_continuations(tiny.model, prefixes, labels, strategy=Strategy.KV_CACHE)
    np.testing.assert_allclose(a.label_logprob, b.label_logprob, atol=1e-4)
    np.testing.assert_allclose(a.prefix_logprob, b.prefix_logprob, atol=1e-4)
    # the label modes skip the prefix's vocabulary projection: same label numbers
    c = score_continuations(tiny.model, prefixes, labels, strategy=Strategy.TREE, need_prefix=False)
    np.testing.assert_allclose(c.label_logprob, a.label_logprob, atol=1e-5)
    assert np.isnan(c.prefix_logprob).all()


def test_empty_inputs_are_refused(tiny: LoadedModel) -> None:
    with pytest.raises(ValueError):
        score_continuations(tiny.model, [], [[1]])
    with pytest.raises(ValueError):
        score_continuations(tiny.model, [[1]], [[]])


@pytest.mark.parametrize("mode", [ScoreMode.THESIS, ScoreMode.LABEL, ScoreMode.LABEL_CALIBRATED])
def test_modes_give_distributions_and_uniform_for_empty(tiny: LoadedModel, mode: ScoreMode) -> None:
    scorer = LanguageScorer(tiny.model, tiny.tokenizer)
    descriptions = [describe_words(c) for c in CONTEXTS] + [describe_words([])]
    results = scorer.score(descriptions, LABELS, mode)
    assert len(results) == len(descriptions)
    for r in results[:-1]:
        assert r.probabilities.shape == (len(LABELS),)
        assert r.probabilities.sum() == pytest.approx(1.0)
        assert not r.empty
        assert np.ptp(r.probabilities) > 1e-3  # the model's evidence, not uniform
    assert results[-1].empty
    np.testing.assert_allclose(results[-1].probabilities, 1 / len(LABELS))
    assert results[0].sentences[2] == "A room containing bed, lamp, nightstand, and potted plant."


def test_label_modes_follow_their_definitions(tiny: LoadedModel) -> None:
    scorer = LanguageScorer(tiny.model, tiny.tokenizer)
    contexts = [describe_words(c).context for c in CONTEXTS]
    label = scorer.logits(contexts, LABELS, ScoreMode.LABEL)
    calibrated = scorer.logits(contexts, LABELS, ScoreMode.LABEL_CALIBRATED)
    prior = scorer.logits(["A room containing"], LABELS, ScoreMode.LABEL)
    np.testing.assert_allclose(calibrated, label - prior, atol=1e-4)
    # a batch result does not depend on what else is in the batch
    alone = scorer.logits(contexts[1:2], LABELS, ScoreMode.THESIS)
    np.testing.assert_allclose(scorer.logits(contexts, LABELS, ScoreMode.THESIS)[1:2], alone, atol=1e-5)


def test_product_of_experts() -> None:
    from services.scorer.core.modes import product_of_experts

    a = np.array([0.7, 0.2, 0.1])
    b = np.array([0.1, 0.6, 0.3])
    got = product_of_experts(a, b)
    expected = np.sqrt(a * b) / np.sqrt(a * b).sum()
    np.testing.assert_allclose(got, expected)
    np.testing.assert_allclose(product_of_experts(a, a), a)
    zero = product_of_experts(np.array([1.0, 0.0]), np.array([0.5, 0.5]))
    assert zero.sum() == pytest.approx(1.0) and zero[0] > 0.999
