"""Paired comparison of two settings on the episodes both ran (same scene, goal and start).

Two policies run on the same episodes are not independent samples: the house and the start decide
much of the outcome. A paired test asks only about the episodes where the two differ.

- Success: the exact McNemar test (a two-sided binomial sign test on the discordant episodes,
  those that one setting solved and the other did not).
- SPL: the mean per-episode difference with a percentile bootstrap 95% interval over episodes
  (a fixed seed, so the figures are reproducible).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from math import comb
from typing import Any

import numpy as np

from services.orchestrator.core.summary import policy_label

BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0


def episode_of(record: Mapping[str, Any]) -> tuple[str, str, str]:
    """The episode a record ran (the same for every setting)."""
    given = record.get("file_episode_id")
    which = f"file-{given}" if given is not None else str(record["episode_index"])
    return str(record["scene"]), str(record["goal"]), which


@dataclass(frozen=True)
class Paired:
    reference: str
    other: str
    episodes: int
    reference_sr: float
    other_sr: float
    only_reference: int  # episodes the reference solved and the other did not
    only_other: int
    mcnemar_p: float
    spl_diff: float  # other minus reference, mean over the paired episodes
    spl_diff_low: float
    spl_diff_high: float


def mcnemar_exact_p(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value: P(a split at least this uneven | no difference)."""
    n = only_a + only_b
    if n == 0:
        return 1.0
    k = min(only_a, only_b)
    tail = sum(comb(n, i) for i in range(k + 1)) / 2**n
    return float(min(1.0, 2.0 * tail))


def _bootstrap_mean_ci(diffs: np.ndarray) -> tuple[float, float]:
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    picks = rng.integers(0, len(diffs), size=(BOOTSTRAP_RESAMPLES, len(diffs)))
    means = diffs[picks].mean(axis=1)
    low, high = np.quantile(means, [0.025, 0.975])
    return float(low), float(high)


def compare(records: Iterable[Mapping[str, Any]], reference: str) -> list[Paired]:
    """Each other setting against ``reference`` (a ``policy_label``) on the episodes both ran.
    Episodes that failed for a system reason are left out of both sides."""
    by_setting: dict[str, dict[tuple[str, str, str], Mapping[str, Any]]] = {}
    for record in records:
        if record.get("failure_reason"):
            continue
        by_setting.setdefault(policy_label(record), {})[episode_of(record)] = record
    if reference not in by_setting:
        known = ", ".join(repr(label) for label in sorted(by_setting)) or "none"
        raise ValueError(f"no record of the reference setting {reference!r}; the settings are: {known}")
    ref = by_setting[reference]
    out = []
    for label in sorted(by_setting):
        if label == reference:
            continue
        shared = sorted(set(ref) & set(by_setting[label]))
        if not shared:
            continue
        a = [ref[e] for e in shared]
        b = [by_setting[label][e] for e in shared]
        wins_a = sum(1 for x, y in zip(a, b, strict=True) if x["success"] and not y["success"])
        wins_b = sum(1 for x, y in zip(a, b, strict=True) if y["success"] and not x["success"])
        diffs = np.array([float(y["spl"]) - float(x["spl"]) for x, y in zip(a, b, strict=True)])
        low, high = _bootstrap_mean_ci(diffs)
        out.append(
            Paired(
                reference=reference,
                other=label,
                episodes=len(shared),
                reference_sr=sum(bool(x["success"]) for x in a) / len(a),
                other_sr=sum(bool(y["success"]) for y in b) / len(b),
                only_reference=wins_a,
                only_other=wins_b,
                mcnemar_p=mcnemar_exact_p(wins_a, wins_b),
                spl_diff=float(diffs.mean()),
                spl_diff_low=low,
                spl_diff_high=high,
            )
        )
    return out


def format_paired(rows: list[Paired]) -> str:
    if not rows:
        return "(no setting shares episodes with the reference)"
    ref = rows[0].reference
    lines = [
        f"| against {ref} | episodes | SR {ref} | SR other | solved only by {ref} | solved only by other "
        "| McNemar p | SPL other - ref [95% CI] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.other} | {r.episodes} | {r.reference_sr:.3f} | {r.other_sr:.3f} | {r.only_reference} "
            f"| {r.only_other} | {r.mcnemar_p:.3f} | {r.spl_diff:+.3f} [{r.spl_diff_low:+.3f}, "
            f"{r.spl_diff_high:+.3f}] |"
        )
    return "\n".join(lines)
