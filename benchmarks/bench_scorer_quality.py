"""Scorer quality: does each mode put the goal a person would expect first?

Two sets of room contexts (``--contexts hand|sim|both``, default both):

* ``hand``: benchmarks/data/scorer/rooms.json, written from common knowledge of homes
  (objects as a COCO detector reports them);
* ``sim``: built from frames of the simulator's validation houses (default
  ``procgen:100020-100039``) as the shipped YOLO detector reports them
  (benchmarks/scorer_sim_contexts.py: one context per goal a room holds, that goal left out;
  cached in benchmarks/data/scorer/sim_contexts_<detector>.json, rebuilt with ``--rebuild``);
  ``--sim-detector ground-truth`` (or ``both``) adds the contexts a perfect detector gives.

Each set is scored in requests of 4 contexts x 6 labels, per mode (and weight dtype), and
for each the script prints per mode:

* top-1: the best label is the expected goal (strict), or the expected goal or
  another reasonable one (lenient), over the non-empty contexts;
* P(expected): mean probability of the expected goal (chance: 1/6 = 0.167);
* frontier AUC: for each goal, the chance that a context where it is expected gets a
  higher P(goal) than one where it is not (then averaged over goals): what frontier
  selection needs, since it compares one goal's probability across frontiers;
* pick-1-of-4: of 4 frontiers, one where the goal is expected and 3 where it is not
  (2,000 seeded draws), how often that one has the highest P(goal) (chance 0.25);
* latency: median milliseconds per request of 4 contexts (uncached, in-process).

Sim contexts of rooms that hold no goal category (kind ``no-goal``) are not in top-1 or
P(expected); they are scored and reported apart, as AUC and pick4 with them added as
negatives of every goal (columns AUC+ng, pick4+ng). Contexts with no objects (kind ``empty``)
must get the uniform distribution in every mode and are not in the other figures.

    .venv/bin/python benchmarks/bench_scorer_quality.py [--contexts hand|sim|both]
        [--sim-detector yolo|ground-truth|both] [--seeds 100020-100039] [--rebuild]
        [--model NAME_OR_FOLDER] [--threads N] [--json-out FILE]
        [--runtimes torch,onnx-float32,onnx-int8,onnx-int8-weights] [--modes label,ensemble]

``--runtimes``: which runtimes score (default torch): ``torch`` (float32, and bfloat16 unless
``--no-bf16``) and ``onnx-<precision>`` (services/scorer/runtime.py; the embedding mode then runs
on onnxruntime too). Every runtime scores the same contexts in the same run.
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

from benchmarks import scorer_sim_contexts as sim_contexts  # noqa: E402
from objnav.contracts.scorer import ScoreMode  # noqa: E402
from services.orchestrator.core.value import among_unseen_labels  # noqa: E402
from services.scorer.core.descriptions import describe_words  # noqa: E402
from services.scorer.core.lm import PACKAGED_SMOLLM2, load_causal_lm  # noqa: E402
from services.scorer.core.modes import EmbeddingScorer, LanguageScorer, ensemble  # noqa: E402
from services.scorer.core.onnx_export import Precision  # noqa: E402
from services.scorer.models import load_embedding  # noqa: E402
from services.scorer.runtime import Runtime, load_onnx_language  # noqa: E402
from services.scorer.settings import PACKAGED_MINILM  # noqa: E402

DATA = ROOT / "benchmarks" / "data" / "scorer" / "rooms.json"
REQUEST_SIZE = 4


def frontier_ranking(
    probs: dict[str, list[float]],
    rows: list[dict[str, Any]],
    labels: list[str],
    draws: int = 2000,
    extra_negatives: list[dict[str, Any]] | None = None,
    skip_named: bool = False,
) -> tuple[float, float, dict[str, tuple[float, float]]]:
    """Mean over goals of the pairwise AUC, the pick-1-of-4 rate (seeded draws), and both per goal.

    ``extra_negatives``: contexts that are negatives of every goal (rooms holding none).
    ``skip_named``: leave out of a goal's pairs the contexts that name it (seen through a door):
    an agent that sees the goal goes to it, no frontier is chosen."""
    rng = random.Random(0)
    per_goal: dict[str, tuple[float, float]] = {}
    aucs: list[float] = []
    picks: list[int] = []
    for g, label in enumerate(labels):
        pos = [c["id"] for c in rows if c["expected"] == label]
        neg = [c["id"] for c in rows if c["expected"] != label and label not in c["also"]]
        neg += [c["id"] for c in extra_negatives or []]
        if skip_named:
            named = {c["id"] for c in [*rows, *(extra_negatives or [])] if label in c["objects"]}
            pos, neg = [i for i in pos if i not in named], [i for i in neg if i not in named]
        if not pos or len(neg) < 3:
            continue
        pairs = [(probs[i][g] > probs[j][g]) + 0.5 * (probs[i][g] == probs[j][g]) for i in pos for j in neg]
        goal_picks = []
        for _ in range(draws // len(labels)):
            target, others = rng.choice(pos), rng.sample(neg, 3)
            goal_picks.append(int(all(probs[target][g] > probs[o][g] for o in others)))
        aucs.append(statistics.mean(pairs))
        picks += goal_picks
        per_goal[label] = (aucs[-1], statistics.mean(goal_picks))
    return statistics.mean(aucs), statistics.mean(picks), per_goal


def evaluate(score: Any, contexts: list[dict[str, Any]], labels: list[str]) -> dict[str, Any]:
    """``score(descriptions) -> list[Scored]``; returns the figures of one mode."""
    rows = [c for c in contexts if c["kind"] not in ("empty", "no-goal")]
    no_goal = [c for c in contexts if c["kind"] == "no-goal"]
    empties = [c for c in contexts if c["kind"] == "empty"]
    latencies_ms: list[float] = []
    probs: dict[str, list[float]] = {}
    scored = rows + no_goal
    for start in range(0, len(scored), REQUEST_SIZE):
        chunk = scored[start : start + REQUEST_SIZE]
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
    auc, pick, per_goal = frontier_ranking(probs, rows, labels)
    unseen: dict[str, list[float]] = {}
    for c in scored:
        distribution = dict(zip(labels, probs[c["id"]], strict=True))
        unseen[c["id"]] = [among_unseen_labels(distribution, g, c["objects"]) for g in labels]
    auc_unnamed, _, _ = frontier_ranking(probs, rows, labels, skip_named=True)
    auc_unseen, pick_unseen, _ = frontier_ranking(unseen, rows, labels, skip_named=True)
    auc_ng, pick_ng, _ = (
        frontier_ranking(probs, rows, labels, extra_negatives=no_goal) if no_goal else (None,) * 3
    )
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
        "frontier_auc_goal_unnamed": auc_unnamed,
        "frontier_auc_among_unseen": auc_unseen,
        "pick_1_of_4_among_unseen": pick_unseen,
        "per_goal_auc_pick4": per_goal,
        "no_goal_contexts": len(no_goal),
        "frontier_auc_with_no_goal": auc_ng,
        "pick_1_of_4_with_no_goal": pick_ng,
        "latency_ms_median": statistics.median(latencies_ms[1:] or latencies_ms),
        "empty_uniform": empty_uniform,
        "probabilities": probs,
    }


def score_modes(
    contexts: list[dict[str, Any]],
    labels: list[str],
    lm: list[tuple[str, Any, Any]],
    args: Any,
    embedders: dict[str, Any],
) -> dict[str, dict[str, Any]]:
    """Every mode's figures on one context set (``lm``: (variant, model, tokenizer); ``embedders``
    by runtime, ``torch`` or ``onnx``)."""
    results: dict[str, dict[str, Any]] = {}
    label_scores: dict[str, Any] = {}  # per variant: the label mode's results, reused by ensemble
    for dtype, model, tokenizer in lm:
        scorer = LanguageScorer(model, tokenizer)
        scorer.score([describe_words(["sink"])], labels, ScoreMode.LABEL)  # warm-up
        label_scores[dtype] = memo = {}

        def label_mode(ds: list[Any], s: LanguageScorer = scorer, m: dict[Any, Any] = memo) -> Any:
            key = tuple(d.context for d in ds)
            if key not in m:
                m[key] = s.score(ds, labels, ScoreMode.LABEL)
            return m[key]

        for mode in args.modes:
            if mode not in (ScoreMode.THESIS, ScoreMode.LABEL, ScoreMode.LABEL_CALIBRATED):
                continue
            name = f"{mode} ({args.model}, {dtype})"
            score = label_mode if mode == ScoreMode.LABEL else (
                lambda ds, s=scorer, m=mode: s.score(ds, labels, m)
            )
            results[name] = evaluate(score, contexts, labels)
    for runtime, embedder in embedders.items():
        if ScoreMode.EMBEDDING not in args.modes and ScoreMode.ENSEMBLE not in args.modes:
            break
        results[f"embedding ({PACKAGED_MINILM}, T=0.05, {runtime})"] = evaluate(
            lambda ds, e=embedder: e.score(ds, labels), contexts, labels
        )
    for dtype, model, tokenizer in lm:
        embedder = embedders.get("onnx" if dtype.startswith("onnx") else "torch")
        if embedder is not None and ScoreMode.ENSEMBLE in args.modes:
            language = LanguageScorer(model, tokenizer)
            results[f"ensemble (label {dtype} x embedding)"] = evaluate(
                lambda ds, s=language, e=embedder, m=label_scores[dtype]: ensemble(
                    m.get(tuple(d.context for d in ds)) or s.score(ds, labels, ScoreMode.LABEL),
                    e.score(ds, labels),
                ),
                contexts,
                labels,
            )
    return results


def print_table(title: str, contexts: list[dict[str, Any]], results: dict[str, dict[str, Any]]) -> None:
    n = next(iter(results.values()))["contexts"]
    kinds: dict[str, int] = {}
    for c in contexts:
        kinds[c["kind"]] = kinds.get(c["kind"], 0) + 1
    no_goal = kinds.get("no-goal", 0)
    print(f"\n== {title}")
    expected = [c["expected"] for c in contexts if c["kind"] not in ("empty", "no-goal")]
    majority = max(sorted(set(expected)), key=expected.count)
    print(
        f"{len(contexts)} contexts ({kinds}); {n} scored; chance top-1 = 0.167, chance P = 0.167; "
        f"always {majority!r}: top-1 = {expected.count(majority) / len(expected):.2f}"
    )
    extra = f" {'AUC+ng':>7} {'pick4+ng':>8}" if no_goal else ""
    print(
        f"{'mode':<54} {'top1':>5} {'top1+':>6} {'clear':>6} {'ambig':>6} {'P(exp)':>7} {'AUC':>6} "
        f"{'pick4':>6} {'ms/req':>7}{extra} {'AUC-n':>6} {'AUC-u':>6} {'pick4-u':>7}"
    )
    for name, r in results.items():
        row = (
            f"{name:<54} {r['top1_strict']:>5.2f} {r['top1_lenient']:>6.2f} {r['top1_clear']:>6.2f} "
            f"{r['top1_ambiguous']:>6.2f} {r['p_expected']:>7.3f} {r['frontier_auc']:>6.3f} "
            f"{r['pick_1_of_4']:>6.3f} {r['latency_ms_median']:>7.0f}"
        )
        if no_goal:
            row += f" {r['frontier_auc_with_no_goal']:>7.3f} {r['pick_1_of_4_with_no_goal']:>8.3f}"
        row += f" {r['frontier_auc_goal_unnamed']:>6.3f}"
        row += f" {r['frontier_auc_among_unseen']:>6.3f} {r['pick_1_of_4_among_unseen']:>7.3f}"
        print(row)
    print(
        "AUC-n: AUC over the contexts that do not name the goal; AUC-u, pick4-u: the same contexts, the "
        "goal's probability read among the labels a context does not name (llm-value's reading, "
        "services/orchestrator/core/value.py: among_unseen_labels)"
    )
    goals = list(next(iter(results.values()))["per_goal_auc_pick4"])
    print(f"{'per goal: AUC / pick4':<54} " + " ".join(f"{g:>13}" for g in goals))
    for name, r in results.items():
        cells = " ".join(
            f"{r['per_goal_auc_pick4'][g][0]:>6.3f}/{r['per_goal_auc_pick4'][g][1]:.3f}" for g in goals
        )
        print(f"{name:<54} {cells}")
    print("empty contexts uniform in every mode:", all(r["empty_uniform"] for r in results.values()))


def load_variants(runtimes: list[str], args: Any) -> tuple[list[tuple[str, Any, Any]], dict[str, Any]]:
    """(variant name, model, tokenizer) per language-model variant, and the embedders by runtime."""
    variants: list[tuple[str, Any, Any]] = []
    embedders: dict[str, Any] = {}
    if "torch" in runtimes:
        import torch

        if args.threads:
            torch.set_num_threads(args.threads)
        loaded = load_causal_lm(args.model, cache_dir=args.cache_dir)
        variants.append(("float32", loaded.model, loaded.tokenizer))
        if not args.no_bf16:
            import copy

            variants.append(("bfloat16", copy.deepcopy(loaded.model).to(torch.bfloat16), loaded.tokenizer))
        if not args.no_embedding:
            embedders["torch"] = EmbeddingScorer(load_embedding(PACKAGED_MINILM, offline=True))
    for runtime in runtimes:
        if not runtime.startswith("onnx-"):
            continue
        precision = Precision(runtime.removeprefix("onnx-"))
        onnx = load_onnx_language(args.model, args.cache_dir, precision, args.threads)
        variants.append((runtime, onnx.model, onnx.tokenizer))
        if not args.no_embedding and "onnx" not in embedders:
            encoder = load_embedding(
                PACKAGED_MINILM, offline=True, runtime=Runtime.ONNX, cache_dir=args.cache_dir,
                threads=args.threads,
            )
            embedders["onnx"] = EmbeddingScorer(encoder)
    for embedder in embedders.values():
        embedder.score([describe_words(["sink"])], ["bed"])
    return variants, embedders


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--contexts", choices=("hand", "sim", "both"), default="both")
    parser.add_argument("--sim-detector", choices=(*sim_contexts.DETECTORS, "both"), default="yolo")
    parser.add_argument(
        "--seeds", type=sim_contexts.parse_seeds, default=list(sim_contexts.DEFAULT_SEEDS), help="sim houses"
    )
    parser.add_argument("--rebuild", action="store_true", help="render the sim contexts again")
    parser.add_argument("--model", default=PACKAGED_SMOLLM2)
    parser.add_argument("--cache-dir", type=Path, default=Path("~/.cache/objnav/models"))
    parser.add_argument("--no-embedding", action="store_true")
    parser.add_argument("--no-bf16", action="store_true")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--json-out", type=Path, default=None)
    parser.add_argument("--runtimes", default="torch", help="comma-separated: torch, onnx-<precision>")
    parser.add_argument(
        "--modes", default=",".join(m.value for m in ScoreMode), help="comma-separated modes to score"
    )
    args = parser.parse_args()
    runtimes = [r.strip() for r in args.runtimes.split(",") if r.strip()]
    args.modes = [ScoreMode(m.strip()) for m in args.modes.split(",") if m.strip()]
    sets: list[tuple[str, list[dict[str, Any]], list[str]]] = []
    if args.contexts in ("hand", "both"):
        data = json.loads(DATA.read_text())
        sets.append((f"hand-written ({DATA.relative_to(ROOT)})", data["contexts"], data["labels"]))
    if args.contexts in ("sim", "both"):
        detectors = sim_contexts.DETECTORS if args.sim_detector == "both" else (args.sim_detector,)
        built = sim_contexts.load_or_build(args.seeds, detectors, args.rebuild)
        for detector, data in built.items():
            s = data["summary"]
            length = s["length"]
            seeds = f"procgen:{args.seeds[0]}-{args.seeds[-1]}"
            title = (
                f"sim frames, {detector} detector: {seeds}, {s['houses']} houses, "
                f"{s['rooms']} rooms, {s['frames']} frames\ncontext length (objects): min {length['min']}, "
                f"median {length['median']}, mean {length['mean']}, max {length['max']}; "
                f"histogram {length['histogram']}; contexts per expected goal {s['expected']}"
            )
            sets.append((title, data["contexts"], data["labels"]))
    variants, embedders = load_variants(runtimes, args)
    out: dict[str, Any] = {}
    for title, contexts, labels in sets:
        results = score_modes(contexts, labels, variants, args, embedders)
        print_table(title, contexts, results)
        out[title] = results
    if args.json_out:
        args.json_out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
