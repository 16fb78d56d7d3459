"""Tables over finished evaluation runs: the thesis's Table 4.1 beside objnav's figures, and how
often each episode saw its goal (the evidence behind ``goal_min_frames``).

The scripts ``benchmarks/table41.py`` and ``benchmarks/goal_sightings.py`` print these; the
logic lives here so that it is tested and type-checked with the package."""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from services.orchestrator.core.paired import episode_of
from services.orchestrator.core.summary import OUTCOMES, RUN_NAME, outcome, policy_label

THESIS_GIBSON = {  # (SR, SPL, DTG m): Table 4.1's Random walking, Frontier based, Random sample
    # on map, the Random RGB ablation and the thesis's method
    "random-walk": (0.030, 0.030, 2.580),
    "nearest-frontier": (0.417, 0.214, 2.634),
    "random-map-sample": (0.544, 0.288, 1.918),
    "random-rgb": (0.549, 0.102, 2.097),
    "llm-frontier": (0.784, 0.393, 0.750),
}


def load_runs(run_dirs: list[str]) -> list[dict[str, Any]]:
    """Records of each ``RUN_DIR`` or ``RUN_DIR=NAME``; NAME tells a run's settings apart from another
    run of the same policy and detector (its rows show as ``<policy> [NAME]``, summary.policy_label)."""
    records = []
    for given in run_dirs:
        folder, _, name = given.partition("=")
        path = Path(folder) / "results.jsonl"
        if not path.is_file():
            raise FileNotFoundError(
                f"{path} not found: a run folder holds it once an episode has finished "
                "(`objnav eval ... --report` writes it for a run still going)"
            )
        for line in path.read_text().splitlines():
            if line.strip():
                record = json.loads(line)
                if name:
                    record[RUN_NAME] = name
                records.append(record)
    return records


def common_episodes(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The records of the episodes every setting has finished."""
    by_setting: dict[str, set[tuple[str, str, str]]] = defaultdict(set)
    for record in records:
        by_setting[policy_label(record)].add(episode_of(record))
    shared = set.intersection(*by_setting.values()) if by_setting else set()
    return [r for r in records if episode_of(r) in shared]


def side_by_side(summary: dict[str, Any], houses: int) -> str:
    lines = [
        "| method | episodes | houses | SR | SPL | DTG (m) | thesis SR | thesis SPL | thesis DTG (m) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, cells in summary.items():
        cell = cells["all"]
        policy = label.split(" (")[0]
        thesis = THESIS_GIBSON.get(policy) if "(" not in label else None
        ours = f"{cell.success_rate:.3f} | {cell.spl:.3f} | {cell.dtg_m:.3f}"
        theirs = " | ".join(f"{v:.3f}" for v in thesis) if thesis else "- | - | -"
        lines.append(f"| {label} | {cell.episodes} | {houses} | {ours} | {theirs} |")
    return "\n".join(lines)


def sightings(episode_dir: Path, max_steps: int) -> dict[str, Any]:
    result = json.loads((episode_dir / "result.json").read_text())
    trajectory = json.loads((episode_dir / "trajectory.json").read_text())
    goal = result["goal"]
    seen = [
        (step, d["confidence"])
        for step, key in enumerate(trajectory["frame_keys"])
        for d in trajectory["detections"].get(key, [])
        if d["category"] == goal
    ]
    return {
        "episode_key": result["episode_key"],
        "setting": policy_label(result),
        "outcome": outcome(result, max_steps),
        "frames_with_goal": len({step for step, _ in seen}),
        "first_confidence": round(seen[0][1], 3) if seen else None,
    }


def format_sightings(rows: Sequence[dict[str, Any]]) -> str:
    """Markdown: per way an episode ended, how many episodes saw the goal in no, one, or two or
    more frames (rows of :func:`sightings`)."""
    counts: Counter[tuple[str, str]] = Counter()
    for row in rows:
        n = row["frames_with_goal"]
        counts[row["outcome"], "never" if n == 0 else "1 frame" if n == 1 else ">= 2 frames"] += 1
    lines = ["| how the episode ended | episodes | never | 1 frame | >= 2 frames |", "|---|---|---|---|---|"]
    for name in [o for o in OUTCOMES if any(k[0] == o for k in counts)]:
        cells = [counts[name, k] for k in ("never", "1 frame", ">= 2 frames")]
        lines.append(f"| {name} | {sum(cells)} | " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)
