"""Do the scorer's runtimes give the same scores? torch float32 against onnxruntime, on the same contexts.

Every context of benchmarks/data/scorer/rooms.json and of the cached sim contexts
(benchmarks/data/scorer/sim_contexts_yolo.json, see bench_scorer_quality.py) is scored in
requests of 4 contexts x 6 labels by the torch runtime (float32) and by each onnx precision
(services/scorer/runtime.py), in one process, one after the other on each request. Printed per
mode: the largest and median absolute difference of the mode's log-score (the summed label
log-probability, its calibrated difference, or the sentence's mean token log-probability), of
the softmax probabilities, how often the best label is the same, and the median milliseconds per
request of each runtime; for the embedding model the largest difference of a cosine similarity.
The ranking figures (AUC, pick-1-of-4) of the same runtimes come from
``bench_scorer_quality.py --runtimes torch,onnx-float32,...``.

    .venv/bin/python benchmarks/bench_scorer_onnx.py [--precisions float32,int8,int8-weights] [--threads 1]
        [--every K]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.scorer.core.descriptions import describe_words  # noqa: E402
from services.scorer.core.logprobs import softmax  # noqa: E402
from services.scorer.core.modes import LM_MODES, LanguageScorer  # noqa: E402
from services.scorer.core.onnx_export import Precision  # noqa: E402
from services.scorer.models import load_embedding  # noqa: E402
from services.scorer.runtime import Runtime, load_onnx_language  # noqa: E402
from services.scorer.settings import PACKAGED_MINILM, ScorerSettings  # noqa: E402

REQUEST_SIZE = 4
DATA = ROOT / "benchmarks" / "data" / "scorer"


def contexts() -> tuple[list[str], list[str]]:
    """(non-empty contexts of every set, the labels)."""
    hand = json.loads((DATA / "rooms.json").read_text())
    rows = [c["objects"] for c in hand["contexts"]]
    sim = DATA / "sim_contexts_yolo.json"
    if sim.exists():
        rows += [c["objects"] for c in json.loads(sim.read_text())["contexts"]]
    texts = [describe_words(objects).context for objects in rows if objects]
    return texts, list(hand["labels"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--precisions", default="float32,int8,int8-weights")
    parser.add_argument("--threads", type=int, default=1, help="intra-op threads of both runtimes")
    parser.add_argument("--every", type=int, default=1, help="score every k-th context only (a shorter run)")
    args = parser.parse_args()
    import torch

    from services.scorer.core.lm import load_causal_lm

    torch.set_num_threads(args.threads)
    settings = ScorerSettings()
    texts, labels = contexts()
    texts = texts[:: max(args.every, 1)]
    print(f"{len(texts)} contexts x {len(labels)} labels, requests of {REQUEST_SIZE}; "
          f"{args.threads} thread(s); load average {os.getloadavg()[0]:.1f} at start")
    loaded = load_causal_lm(settings.model, cache_dir=settings.model_cache_dir)
    scorers: dict[str, LanguageScorer] = {"torch-float32": LanguageScorer(loaded.model, loaded.tokenizer)}
    for name in [p.strip() for p in args.precisions.split(",") if p.strip()]:
        onnx = load_onnx_language(settings.model, settings.model_cache_dir, Precision(name), args.threads)
        scorers[f"onnx-{name}"] = LanguageScorer(onnx.model, onnx.tokenizer)
    chunks = [texts[i : i + REQUEST_SIZE] for i in range(0, len(texts), REQUEST_SIZE)]
    print(f"{'mode':<18} {'runtime':<20} {'max |d log|':>11} {'median':>8} {'max |d p|':>9} "
          f"{'same top-1':>10} {'ms/req':>7} {'torch ms':>8}")
    for mode in LM_MODES:
        out: dict[str, list[np.ndarray]] = {k: [] for k in scorers}
        ms: dict[str, list[float]] = {k: [] for k in scorers}
        for chunk in chunks:
            for name, scorer in scorers.items():
                began = time.perf_counter()
                out[name].append(scorer.logits(chunk, labels, mode))
                ms[name].append((time.perf_counter() - began) * 1000)
        want = np.concatenate(out["torch-float32"])
        for name in scorers:
            if name == "torch-float32":
                continue
            got = np.concatenate(out[name])
            diff = np.abs(got - want)
            dp = np.abs(softmax(got) - softmax(want)).max()
            same = float((got.argmax(1) == want.argmax(1)).mean())
            print(f"{mode:<18} {name:<20} {diff.max():11.2e} {np.median(diff):8.1e} {dp:9.2e} {same:10.3f} "
                  f"{statistics.median(ms[name][1:]):7.0f} {statistics.median(ms['torch-float32'][1:]):8.0f}")
    embedding_agreement(texts, labels, settings, args.threads)


def embedding_agreement(texts: list[str], labels: list[str], settings: Any, threads: int) -> None:
    from services.scorer.core.modes import EmbeddingScorer

    torch_encoder = load_embedding(PACKAGED_MINILM, offline=True)
    onnx_encoder = load_embedding(
        PACKAGED_MINILM, offline=True, runtime=Runtime.ONNX, cache_dir=settings.model_cache_dir,
        threads=threads,
    )
    sentences = texts
    label_texts = [EmbeddingScorer.label_text(x) for x in labels]
    cos = {}
    for name, encoder in (("torch", torch_encoder), ("onnx", onnx_encoder)):
        rows = np.concatenate([encoder.encode(sentences[i : i + 16]) for i in range(0, len(sentences), 16)])
        cos[name] = rows @ encoder.encode(label_texts).T
    diff = np.abs(cos["onnx"] - cos["torch"])
    same = float((cos["onnx"].argmax(1) == cos["torch"].argmax(1)).mean())
    print(f"embedding ({PACKAGED_MINILM}): onnx-float32 vs torch, cosine similarity max |d| "
          f"{diff.max():.2e}, median {np.median(diff):.1e}; same top-1 {same:.3f}")


if __name__ == "__main__":
    main()
