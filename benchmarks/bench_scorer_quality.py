"""Scorer quality: does each mode put the goal a person would expect first?

Scores the room contexts of benchmarks/data/scorer/rooms.json (written from common
knowledge of homes; objects as a COCO detector reports them) in requests of 4
contexts x 6 labels, per mode (and weight dtype), and prints per mode:

* top-1: the best label is the expected goal (strict), or the expected goal or
  another reasonable one (lenient), over the non-empty contexts;
* P(expected): mean probability of the expected goal (chance: 1/6 = 0.167);
* frontier AUC: for each goal, the chance that a context where it is expected gets a
  higher P(goal) than one where it is not (then averaged over goals): what frontier
  selection needs, since it compares one goal's probability across frontiers;
* pick-1-of-4: of 4 frontiers, one where the goal is expected and 3 where it is not
  (2,000 seeded draws), how often that one has the highest P(goal) (chance 0.25);
* latency: median milliseconds per request of 4 contexts (uncached, in-process).

    .venv/bin/python benchmarks/bench_scorer_quality.py [--model NAME_OR_FOLDER] [--json-out FILE]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from objnav.contracts.scorer import ScoreMode  # noqa: E402
from services.scorer.core.descriptions import describe_words  # noqa: E402
from services.scorer.core.lm import PACKAGED_SMOLLM2, load_causal_lm  # noqa: E402
from services.scorer.core.modes import EmbeddingScorer, LanguageScorer, ensemble  # noqa: E402
from services.scorer.models import load_embedding  # noqa: E402
from services.scorer.settings import PACKAGED_MINILM  # noqa: E402

DATA = ROOT / "benchmarks" / "data" / "scorer" / "rooms.json"
REQUEST_SIZE = 4


def frontier_ranking(
    probs: dict[str, list[float]], rows: list[dict[str, Any]], labels: list[str], draws: int = 2000
) -> tuple[float, float]:
    """Mean over goals of the pairwise AUC, and the pick-1-of-4 rate (seeded draws)."""
    rng = random.Random(0)
    aucs: list[float] = []
    picks: list[int] = []
    for g, label in enumerate(labels):
        pos = [c["id"] for c in rows if c["expected"] == label]
        neg = [c["id"] for c in rows if c["expected"] != label and label not in c["also"]]
        if not pos or len(neg) < 3:
            continue
        pairs = [(probs[i][g] > probs[j][g]) + 0.5 * (probs[i][g] == probs[j][g]) for i in pos for j in neg]
        aucs.append(statistics.mean(pairs))
        for _ in range(draws // len(labels)):
            target, others = rng.choice(pos), rng.sample(neg, 3)
            picks.append(int(all(probs[target][g] > probs[o][g] for o in others)))
    return statistics.mean(aucs), statistics.mean(picks)


def evaluate(score: Any, contexts: list[dict[str, Any]], labels: list[str]) -> dict[str, Any]:
    """``score(descriptions) -> list[Scored]``; returns the figures of one mode."""
    rows = [c for c in contexts if c["kind"] != "empty"]
    empties = [c for c in contexts if c["kind"] == "empty"]
    latencies_ms: list[float] = []
    probs: dict[str, list[float]] = {}
    for start in range(0, len(rows), REQUEST_SIZE):
        chunk = rows[start : start + REQUEST_SIZE]
        descriptions = [describe_words(c["objects"]) for c in chunk]
        began = time.perf_counter()
        results = score(descriptions)
        latencies_ms.append((time.perf_counter() - began) * 1000)
        for c, r in zip(chunk, results, strict=True):
            probs[c["id"]] = [float(p) for p in r.probabilities]
    strict = lenient = 0
    p_expected: list[float] = []
    by_kind: dict[str, list[int]] = {"clear": [], "ambiguous": []}
    for c in rows:
        p = probs[c["id"]]
        best = labels[max(range(len(labels)), key=p.__getitem__)]
        hit = best == c["expected"]
        strict += hit
        lenient += hit or best in c["also"]
        by_kind[c["kind"]].append(int(hit))
        p_expected.append(p[labels.index(c["expected"])])
    auc, pick = frontier_ranking(probs, rows, labels)
    empty_uniform = (
        all(
            max(r.probabilities) - min(r.probabilities) < 1e-9
            for r in score([describe_words(c["objects"]) for c in empties])
        )
        if empties
        else True
    )
    return {
        "contexts": len(rows),
        "top1_strict": strict / len(rows),
        "top1_lenient": lenient / len(rows),
        "top1_clear": statistics.mean(by_kind["clear"]) if by_kind["clear"] else None,
        "top1_ambiguous": statistics.mean(by_kind["ambiguous"]) if by_kind["ambiguous"] else None,
        "p_expected": statistics.mean(p_expected),
        "frontier_auc": auc,
        "pick_1_of_4": pick,
        "latency_ms_median": statistics.median(latencies_ms[1:] or latencies_ms),
        "empty_uniform": empty_uniform,
        "probabilities": probs,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=PACKAGED_SMOLLM2)
    parser.add_argument("--cache-dir", type=Path, default=Path("~/.cache/objnav/models"))
    parser.add_argument("--no-embedding", action="store_true")
    parser.add_argument("--no-bf16", action="store_true")
    parser.add_argument("--json-out", type=Path, default=None)
    args = parser.parse_args()

    import torch

    data = json.loads(DATA.read_text())
    contexts, labels = data["contexts"], data["labels"]
    loaded = load_causal_lm(args.model, cache_dir=args.cache_dir)
    variants: list[tuple[str, Any]] = [("float32", loaded.model)]
    if not args.no_bf16:
        import copy

        variants.append(("bfloat16", copy.deepcopy(loaded.model).to(torch.bfloat16)))
    results: dict[str, dict[str, Any]] = {}
    for dtype, model in variants:
        scorer = LanguageScorer(model, loaded.tokenizer)
        scorer.score([describe_words(["sink"])], labels, ScoreMode.LABEL)  # warm-up
        for mode in (ScoreMode.THESIS, ScoreMode.LABEL, ScoreMode.LABEL_CALIBRATED):
            name = f"{mode} ({args.model}, {dtype})"
            results[name] = evaluate(lambda ds, s=scorer, m=mode: s.score(ds, labels, m), contexts, labels)
    if not args.no_embedding:
        embedder = EmbeddingScorer(load_embedding(PACKAGED_MINILM, offline=True))
        embedder.score([describe_words(["sink"])], labels)
        results[f"embedding ({PACKAGED_MINILM}, T=0.05)"] = evaluate(
            lambda ds: embedder.score(ds, labels), contexts, labels
        )
        for dtype, model in variants:
            lm = LanguageScorer(model, loaded.tokenizer)
            results[f"ensemble (label {dtype} x embedding)"] = evaluate(
                lambda ds, s=lm: ensemble(s.score(ds, labels, ScoreMode.LABEL), embedder.score(ds, labels)),
                contexts,
                labels,
            )
    n = next(iter(results.values()))["contexts"]
    kinds = {k: sum(c["kind"] == k for c in contexts) for k in ("clear", "ambiguous", "empty")}
    print(f"{len(contexts)} contexts ({kinds}); {n} scored; chance top-1 = 0.167, chance P = 0.167")
    print(
        f"{'mode':<54} {'top1':>5} {'top1+':>6} {'clear':>6} {'ambig':>6} {'P(exp)':>7} {'AUC':>6} "
        f"{'pick4':>6} {'ms/req':>7}"
    )
    for name, r in results.items():
        print(
            f"{name:<54} {r['top1_strict']:>5.2f} {r['top1_lenient']:>6.2f} {r['top1_clear']:>6.2f} "
            f"{r['top1_ambiguous']:>6.2f} {r['p_expected']:>7.3f} {r['frontier_auc']:>6.3f} "
            f"{r['pick_1_of_4']:>6.3f} {r['latency_ms_median']:>7.0f}"
        )
    print("empty contexts uniform in every mode:", all(r["empty_uniform"] for r in results.values()))
    if args.json_out:
        args.json_out.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
