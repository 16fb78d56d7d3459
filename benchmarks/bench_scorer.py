"""Scorer speed: one request of 4 frontiers x 6 labels (uncached, cached) and a warm start, each
through the real service (uvicorn + redis-server) beside the in-process call, in the same run.

Also, in-process, the ways to run the model on a request's 24 sentences: a naive padded batch
of the full sentences, the shared-prefix strategies ``tree`` (default) and ``kv-cache``, in
float32 and bfloat16.

Targets (SmolLM2-135M, this machine): uncached <= 150 ms median, cached <= 3 ms, warm start < 10 s.

    .venv/bin/python benchmarks/bench_scorer.py [--repeats 15] [--starts 3]
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402

from objnav.clients.scorer import ScorerClient  # noqa: E402
from objnav.contracts.common import GOAL_CATEGORIES  # noqa: E402
from objnav.contracts.scorer import FrontierObjects, ScoreDescriptionsRequest  # noqa: E402
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until  # noqa: E402

WORDS = [
    "sink", "toothbrush", "cup", "bottle", "oven", "microwave", "refrigerator", "toaster", "dining table",
    "book", "clock", "vase", "laptop", "keyboard", "mouse", "remote", "cell phone", "teddy bear",
    "suitcase", "handbag", "backpack", "umbrella", "bench", "wine glass", "bowl", "fork", "knife",
    "spoon", "scissors", "hair drier", "cat", "dog",
]  # fmt: skip


def median_ms(samples_s: list[float]) -> float:
    return statistics.median(samples_s) * 1000


def requests(n: int, seed: int, mode: str) -> list[ScoreDescriptionsRequest]:
    """``n`` requests of 4 frontiers with distinct random contexts (never cached)."""
    rng = random.Random(seed)
    words = WORDS
    out = []
    for _ in range(n):
        frontiers = [
            FrontierObjects(id=f"f{i}", objects=rng.sample(words, rng.randint(2, 5))) for i in range(4)
        ]
        out.append(ScoreDescriptionsRequest(goal="bed", mode=mode, frontiers=frontiers))
    return out


def timed(call: Callable[[], Any]) -> float:
    began = time.perf_counter()
    call()
    return time.perf_counter() - began


def naive_padded_batch(model: Any, tokenizer: Any, sentences: list[str]) -> Any:
    """The baseline: every full sentence in one right-padded batch (nothing shared)."""
    import torch

    ids = [tokenizer(s, add_special_tokens=False)["input_ids"] for s in sentences]
    width = max(map(len, ids))
    batch = torch.zeros((len(ids), width), dtype=torch.long)
    mask = torch.zeros((len(ids), width), dtype=torch.long)
    for i, row in enumerate(ids):
        batch[i, : len(row)] = torch.tensor(row)
        mask[i, : len(row)] = 1
    with torch.inference_mode():
        logp = torch.log_softmax(model(input_ids=batch, attention_mask=mask).logits.float(), -1)
        tok = torch.gather(logp[:, :-1], 2, batch[:, 1:, None])[..., 0] * mask[:, 1:]
        return tok.sum(-1) / (mask[:, 1:].sum(-1))


def core_strategies(repeats: int, threads: int) -> None:
    import copy

    import torch

    if threads:
        torch.set_num_threads(threads)
    from services.scorer.core.descriptions import describe_words, sentence
    from services.scorer.core.lm import PACKAGED_SMOLLM2, load_causal_lm
    from services.scorer.core.modes import LanguageScorer
    from services.scorer.core.scoring import Strategy

    loaded = load_causal_lm(PACKAGED_SMOLLM2, cache_dir=Path("~/.cache/objnav/models"))
    reqs = requests(repeats + 1, seed=7, mode="label")
    print("\nin-process model work for 4 frontiers x 6 labels (median ms; same contexts for all rows):")
    models = {"float32": loaded.model, "bfloat16": copy.deepcopy(loaded.model).to(torch.bfloat16)}
    for dtype, model in models.items():
        rows: dict[str, list[float]] = {"naive padded batch (24 sentences)": []}
        rows.update({f"shared prefix: {s}": [] for s in Strategy})
        scorers = {s: LanguageScorer(model, loaded.tokenizer, s) for s in Strategy}
        for n, req in enumerate(reqs):
            descriptions = [describe_words(f.objects) for f in req.frontiers]
            sentences = [sentence(d.names, x) for d in descriptions for x in GOAL_CATEGORIES]
            samples = {
                "naive padded batch (24 sentences)": timed(
                    lambda s=sentences, m=model: naive_padded_batch(m, loaded.tokenizer, s)
                )
            }
            for strategy, scorer in scorers.items():
                samples[f"shared prefix: {strategy}"] = timed(
                    lambda sc=scorer, d=descriptions: sc.score(d, GOAL_CATEGORIES, "thesis")  # type: ignore[arg-type]
                )
            if n:  # the first round warms up
                for name, value in samples.items():
                    rows[name].append(value)
        base = median_ms(rows["naive padded batch (24 sentences)"])
        for name, values in rows.items():
            print(f"  {dtype:<9} {name:<36} {median_ms(values):7.1f} ms   x{base / median_ms(values):4.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--starts", type=int, default=3)
    parser.add_argument("--mode", default="label")
    parser.add_argument(
        "--threads",
        type=int,
        default=0,
        help="OBJNAV_SCORER_TORCH_THREADS for both sides (0: torch's default)",
    )
    parser.add_argument("--dtype", default="auto", choices=["auto", "float32", "bfloat16"])
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")

    from services.scorer.local import LocalScorer
    from services.scorer.models import Models
    from services.scorer.settings import ScorerSettings

    redis = RedisServer()
    redis.start()
    logs = Path(tempfile.mkdtemp(prefix="bench-scorer-"))
    settings = ScorerSettings(
        redis_url=redis.url, load_in_background=False, torch_threads=args.threads, dtype=args.dtype
    )
    service_env = {
        "OBJNAV_SCORER_REDIS_URL": redis.url,
        "OBJNAV_SCORER_TORCH_THREADS": str(args.threads),
        "OBJNAV_SCORER_DTYPE": args.dtype,
    }
    try:
        # Warm start: weights already converted (the first load here converts them if needed).
        Models(settings).load()
        local_starts = []
        for _ in range(args.starts):
            models = Models(settings)
            local_starts.append(timed(models.load))
            assert models.readiness() is None, models.reason
        service_starts = []
        proc = None
        for i in range(args.starts):
            port = free_port()
            began = time.perf_counter()
            proc = ServiceProcess("scorer", service_env, port, logs)
            proc.wait_responding(60)
            wait_until(
                lambda p=proc: httpx.get(f"{p.url}/readyz", timeout=5).status_code == 200,
                60,
                "scorer ready",
                poll_s=0.02,
            )
            service_starts.append(time.perf_counter() - began)
            if i < args.starts - 1:
                proc.stop()
        assert proc is not None
        local = LocalScorer(settings)
        reqs = requests(args.repeats + 1, seed=1, mode=args.mode)
        http_uncached, local_uncached = [], []
        with httpx.Client(base_url=proc.url, timeout=30) as http:
            client = ScorerClient(http)
            for n, req in enumerate(reqs):  # alternate, so both see the same machine noise
                a, b = (
                    timed(lambda r=req: client.score_descriptions(r)),
                    timed(lambda r=req: local.score_descriptions(r)),
                )
                if n:
                    http_uncached.append(a)
                    local_uncached.append(b)
            hot = reqs[0]
            assert all(f.cached for f in client.score_descriptions(hot).frontiers)
            http_cached = [timed(lambda: client.score_descriptions(hot)) for _ in range(args.repeats * 4)]
            local_cached = [timed(lambda: local.score_descriptions(hot)) for _ in range(args.repeats * 4)]
        proc.stop()
        import torch

        print(
            f"\nscorer ({local.models.model_id}, strategy {settings.strategy}, mode {args.mode}, "
            f"torch threads {torch.get_num_threads()}); median over {args.repeats} requests"
            " of 4 frontiers x 6 labels"
        )
        print(f"{'':<28} {'service (HTTP+Redis)':>21} {'in-process':>11} {'target':>9}")
        print(
            f"{'uncached request':<28} {median_ms(http_uncached):18.1f} ms "
            f"{median_ms(local_uncached):8.1f} ms {'<= 150 ms':>9}"
        )
        print(
            f"{'cached request':<28} {median_ms(http_cached):18.2f} ms {median_ms(local_cached):8.2f} ms"
            f" {'<= 3 ms':>9}"
        )
        print(
            f"{'warm start (to ready)':<28} {statistics.median(service_starts):19.2f} s "
            f"{statistics.median(local_starts):9.2f} s {'< 10 s':>9}"
        )
        print(
            "  (service start: process spawn to /readyz 200, embedding model included; "
            "in-process: Models.load())"
        )
        core_strategies(args.repeats, args.threads)
    finally:
        redis.stop()
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
