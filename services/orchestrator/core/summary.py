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


def policy_label(record: Mapping[str, Any]) -> str:
    detector = record.get("detector", "yolo")
    return str(record["policy"]) if detector == "yolo" else f"{record['policy']} ({detector})"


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
            c = cells.get(cat)
            row.append(
                "-"
                if c is None
                else f"{_fmt(c.success_rate, 2)} / {_fmt(c.spl, 2)} / {_fmt(c.dtg_m, 2)} ({c.episodes})"
            )
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"
