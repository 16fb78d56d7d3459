"""Run summaries: SR, SPL and DTG per policy and per goal category (habitat-lab's definitions).

An episode that failed for a system reason (a service down after retries) carries
``failure_reason`` and is reported apart: it is never counted as a navigation failure.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

ALL = "all"


@dataclass(frozen=True)
class Cell:
    episodes: int
    success_rate: float
    spl: float
    dtg_m: float
    system_failures: int


def _cell(records: list[Mapping[str, Any]]) -> Cell:
    counted = [r for r in records if not r.get("failure_reason")]
    failures = len(records) - len(counted)
    if not counted:
        return Cell(0, float("nan"), float("nan"), float("nan"), failures)
    n = len(counted)
    return Cell(
        episodes=n,
        success_rate=sum(float(bool(r["success"])) for r in counted) / n,
        spl=sum(float(r["spl"]) for r in counted) / n,
        dtg_m=sum(float(r["dtg_m"]) for r in counted) / n,
        system_failures=failures,
    )


def summarise(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Cell]]:
    """``{policy_label: {category or 'all': Cell}}``; the label joins policy and detector."""
    groups: dict[str, dict[str, list[Mapping[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for record in records:
        label = policy_label(record)
        groups[label][ALL].append(record)
        groups[label][str(record["goal"])].append(record)
    return {label: {cat: _cell(rs) for cat, rs in sorted(cats.items())} for label, cats in groups.items()}


RUN_NAME = "run_name"
"""Optional record field (set by benchmarks/table41.py, never by a run): tells two runs of the same
policy and detector apart in a table."""


def policy_label(record: Mapping[str, Any]) -> str:
    detector = record.get("detector", "yolo")
    label = str(record["policy"]) if detector == "yolo" else f"{record['policy']} ({detector})"
    name = record.get(RUN_NAME)
    return f"{label} [{name}]" if name else label


def _fmt(value: float, digits: int = 3) -> str:
    return "-" if value != value else f"{value:.{digits}f}"  # NaN: no counted episode


def format_table(summary: Mapping[str, Mapping[str, Cell]], title: str = "") -> str:
    """A markdown table laid out like the thesis's Table 4.1, then per-category rows."""
    lines = [f"## {title}", ""] if title else []
    lines += ["| method | episodes | SR | SPL | DTG (m) | system failures |", "|---|---|---|---|---|---|"]
    for label, cells in summary.items():
        c = cells[ALL]
        lines.append(
            f"| {label} | {c.episodes} | {_fmt(c.success_rate)} | {_fmt(c.spl)} | {_fmt(c.dtg_m)} "
            f"| {c.system_failures} |"
        )
    lines += ["", "Per goal category (SR / SPL / DTG, episodes):", ""]
    categories = sorted({cat for cells in summary.values() for cat in cells if cat != ALL})
    lines.append("| method | " + " | ".join(categories) + " |")
    lines.append("|---|" + "---|" * len(categories))
    for label, cells in summary.items():
        row = []
        for cat in categories:
            found = cells.get(cat)
            row.append(
                "-"
                if found is None
                else f"{_fmt(found.success_rate, 2)} / {_fmt(found.spl, 2)} / {_fmt(found.dtg_m, 2)} "
                f"({found.episodes})"
            )
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


NEAR_MISS_M = 1.0
STOPPED_NEAR = f"stopped within {NEAR_MISS_M:g} m of the region"
OUTCOMES = (
    "success",
    STOPPED_NEAR,
    "stopped elsewhere",
    "step limit, goal seen",
    "step limit, goal never seen",
    "system failure",
)


def outcome(record: Mapping[str, Any], max_steps: int) -> str:
    """Why an episode ended as it did, one of :data:`OUTCOMES`.

    An episode that ended before ``max_steps`` called ``stop`` (or had nothing left to explore);
    its DTG says whether it stopped just outside the success region or somewhere else. An
    episode that ran out of steps either saw the goal category at some point (it then failed
    to get there) or never saw it (exploration, or the detector, failed). A record does not say
    whether its last action was ``stop``, so a ``stop`` as the very last allowed action counts as
    the step limit.
    """
    if record.get("failure_reason"):
        return "system failure"
    if record["success"]:
        return "success"
    if int(record["steps"]) < max_steps:
        near = float(record["dtg_m"]) <= NEAR_MISS_M
        return STOPPED_NEAR if near else "stopped elsewhere"
    if record.get("goal_seen_at_step") is not None:
        return "step limit, goal seen"
    return "step limit, goal never seen"


def outcomes(records: Iterable[Mapping[str, Any]], max_steps: int) -> dict[str, dict[str, int]]:
    """``{policy_label: {outcome: episodes}}``, every outcome present (0 if none)."""
    counts: dict[str, dict[str, int]] = defaultdict(lambda: dict.fromkeys(OUTCOMES, 0))
    for record in records:
        counts[policy_label(record)][outcome(record, max_steps)] += 1
    return dict(counts)


def format_outcomes(counts: Mapping[str, Mapping[str, int]]) -> str:
    """A markdown table of episodes per outcome, one row per setting."""
    lines = ["| method | " + " | ".join(OUTCOMES) + " |", "|---|" + "---|" * len(OUTCOMES)]
    for label, row in counts.items():
        lines.append(f"| {label} | " + " | ".join(str(row[o]) for o in OUTCOMES) + " |")
    return "\n".join(lines) + "\n"


UNRECORDED = "unrecorded"
"""Stop reason of records written before it was recorded."""


def stop_reasons(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, int]]:
    """``{policy_label: {stop_reason: episodes, 'goals dropped': n}}`` (``EpisodeResult.stop_reason``)."""
    counts: dict[str, dict[str, int]] = defaultdict(dict)
    for record in records:
        row = counts[policy_label(record)]
        reason = str(record.get("stop_reason") or UNRECORDED)
        row[reason] = row.get(reason, 0) + 1
        row["goals dropped"] = row.get("goals dropped", 0) + int(record.get("goals_dropped") or 0)
    return dict(counts)


def format_stop_reasons(counts: Mapping[str, Mapping[str, int]]) -> str:
    """A markdown table of why each setting's episodes ended, and the goals it dropped."""
    reasons = sorted({r for row in counts.values() for r in row if r != "goals dropped"})
    columns = [*reasons, "goals dropped"]
    lines = ["| method | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for label, row in counts.items():
        lines.append(f"| {label} | " + " | ".join(str(row.get(c, 0)) for c in columns) + " |")
    return "\n".join(lines) + "\n"
