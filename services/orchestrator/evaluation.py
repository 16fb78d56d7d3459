"""Evaluation runs: expand a request into episode specs, queue them, collect results.

A run's id is derived from what it evaluates, so re-running the same ``objnav eval``
command continues the same run: finished episodes are kept, unfinished ones redone.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from objnav.contracts.common import GOAL_CATEGORIES
from objnav.contracts.gibson import GibsonError
from objnav.contracts.orchestrator import (
    MAX_RUN_EPISODES,
    MAX_RUN_SCENES,
    EpisodeResult,
    EpisodeSpec,
    OrchestratorError,
    Policy,
    RunRequest,
)
from objnav.contracts.sim import SCENE_ID_PATTERN, ScenePose
from objnav.errors import ObjnavError
from services.orchestrator.core.summary import (
    Cell,
    format_outcomes,
    format_stop_reasons,
    format_table,
    outcomes,
    stop_reasons,
    summarise,
)

MAX_SCENES = MAX_RUN_SCENES
MAX_FILE_EPISODE_ID = 200
_RANGE = re.compile(r"^procgen:(\d+)-(\d+)$")


def parse_scenes(text: str) -> list[str]:
    """'procgen:A-B' (inclusive) or a comma-separated list of scene ids."""
    match = _RANGE.fullmatch(text.strip())
    if match:
        first, last = int(match[1]), int(match[2])
        if last < first or last - first + 1 > MAX_SCENES:
            raise ObjnavError(
                OrchestratorError.BAD_RANGE, f"bad scene range {text!r} (A <= B, at most {MAX_SCENES})"
            )
        return [f"procgen:{seed}" for seed in range(first, last + 1)]
    scenes = list(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))  # once each, in order
    if len(scenes) > MAX_SCENES:
        raise ObjnavError(
            OrchestratorError.RUN_TOO_LARGE,
            f"{len(scenes)} distinct scenes: a run holds at most {MAX_SCENES}",
            scenes=len(scenes),
            limit=MAX_SCENES,
        )
    for scene in scenes:
        if not re.fullmatch(SCENE_ID_PATTERN, scene):
            raise ObjnavError(
                OrchestratorError.INVALID_SCENE,
                f"unknown scene {scene!r}: use procgen:<seed>, procgen:A-B, file:<name> or gibson:<House>",
            )
    if not scenes:
        raise ObjnavError(OrchestratorError.INVALID_SCENE, "no scene given")
    return scenes


def parse_goals(text: str) -> list[str]:
    if text.strip() == "all":
        return list(GOAL_CATEGORIES)
    goals = [g.strip() for g in text.split(",") if g.strip()]
    unknown = [g for g in goals if g not in GOAL_CATEGORIES]
    if unknown or not goals:
        raise ObjnavError(
            OrchestratorError.UNKNOWN_GOAL,
            f"unknown goal(s) {unknown or text!r}; goals are: {', '.join(GOAL_CATEGORIES)} or 'all'",
        )
    return goals


@dataclass(frozen=True)
class GivenEpisode:
    """An episode to run as given (e.g. from a Habitat file), its start in the scene frame."""

    scene: str
    goal: str
    start_scene: ScenePose
    episode_index: int = 0


EpisodeReader = Callable[[Any, str], GivenEpisode]
"""(one unconverted episode, where it is for messages) -> the episode; typed errors if it cannot run."""


def episode_seed(scene: str, file_id: str) -> int:
    """The policy's seed for a given episode: its id in the file, never its position.

    A file cut into parts, filtered or reordered then gives each episode the seed it had in the
    whole file, and so the same actions. A numeric id is the seed itself (the SemExp files' ids
    are their positions, so earlier whole-file runs keep theirs); an episode without an id is named
    by its position (``#i``) and seeded by it; any other id by a hash of scene and id.
    """
    if file_id.isdigit():
        return int(file_id)
    if file_id.startswith("#") and file_id[1:].isdigit():
        return int(file_id[1:])
    return int.from_bytes(hashlib.sha256(f"{scene}/{file_id}".encode()).digest()[:8], "big")


def given_specs(request: RunRequest, read_episode: EpisodeReader) -> list[EpisodeSpec]:
    """One spec per (given episode x policy), every episode checked first; its key names the
    episode by its id in the file (its position when it has none)."""
    source = request.episodes_source or "episodes"
    seen: dict[tuple[str, str], int] = {}
    specs: list[EpisodeSpec] = []
    for i, raw in enumerate(request.episodes or []):
        raw_id = raw.get("episode_id") if isinstance(raw, dict) else None
        where = f"{source} episode {i}" + ("" if raw_id is None else f" (episode_id {raw_id!r})")
        file_id = f"#{i}" if raw_id is None else str(raw_id)
        if len(file_id) > MAX_FILE_EPISODE_ID:
            raise ObjnavError(
                GibsonError.GIBSON_EPISODE_INVALID, f"{where}: episode_id longer than {MAX_FILE_EPISODE_ID}"
            )
        given = read_episode(raw, where)
        if (given.scene, file_id) in seen:
            raise ObjnavError(
                OrchestratorError.DUPLICATE_EPISODE,
                f"{where}: episode {seen[given.scene, file_id]} of {given.scene} has the same episode_id",
                scene=given.scene,
                episode_id=file_id,
            )
        seen[given.scene, file_id] = i
        for policy in request.policies:
            specs.append(
                run_spec(
                    request,
                    given.scene,
                    given.goal,
                    given.episode_index,
                    policy,
                    seed=episode_seed(given.scene, file_id),
                    start_scene=given.start_scene,
                    file_episode_id=file_id,
                )
            )
    return specs


def run_spec(
    request: RunRequest,
    scene: str,
    goal: str,
    episode_index: int,
    policy: Policy,
    *,
    seed: int,
    start_scene: ScenePose | None = None,
    file_episode_id: str | None = None,
) -> EpisodeSpec:
    """One episode of ``request``: the run's detector, step budget and goal rule, for every spec."""
    return EpisodeSpec(
        scene=scene,
        goal=goal,
        episode_index=episode_index,
        policy=policy,
        detector=request.detector,
        seed=seed,
        max_steps=request.max_steps,
        goal_min_frames=request.goal_min_frames,
        stop_rule=request.stop_rule,
        start_scene=start_scene,
        file_episode_id=file_episode_id,
    )


def expand(
    request: RunRequest,
    goals_in_scene: Callable[[str], Sequence[str]],
    read_episode: EpisodeReader | None = None,
) -> tuple[list[EpisodeSpec], int]:
    """All specs of a run: drawn episodes of its scenes (a goal absent from a scene is skipped;
    second value: how many), then its given episodes (each must run: typed errors otherwise)."""
    _check_size(request)
    specs: list[EpisodeSpec] = []
    skipped = 0
    if request.scenes:
        specs, skipped = _drawn_specs(request, request.scenes, goals_in_scene)
    if request.episodes:
        if read_episode is None:
            raise ValueError("a run with given episodes needs an episode reader")
        specs += given_specs(request, read_episode)
    return specs, skipped


def _check_size(request: RunRequest) -> None:
    """Refuse a run over MAX_RUN_EPISODES from its request alone, before any scene is loaded."""
    drawn = 0
    if request.scenes:
        per_scene = len(parse_goals(request.goals)) * request.episodes_per_goal
        drawn = len(parse_scenes(request.scenes)) * per_scene * len(request.policies)
    total = drawn + len(request.episodes or []) * len(request.policies)
    if total > MAX_RUN_EPISODES:
        raise ObjnavError(
            OrchestratorError.RUN_TOO_LARGE,
            f"the run would hold up to {total} episodes (scenes x goals x episodes_per_goal x policies, "
            f"plus given episodes x policies): at most {MAX_RUN_EPISODES}",
            episodes=total,
            limit=MAX_RUN_EPISODES,
        )


def _drawn_specs(
    request: RunRequest, scenes: str, goals_in_scene: Callable[[str], Sequence[str]]
) -> tuple[list[EpisodeSpec], int]:
    goals = parse_goals(request.goals)
    specs: list[EpisodeSpec] = []
    skipped = 0
    for scene in parse_scenes(scenes):
        present = set(goals_in_scene(scene))
        for goal in goals:
            if goal not in present:
                skipped += len(request.policies) * request.episodes_per_goal
                continue
            for index in range(request.episodes_per_goal):
                for policy in request.policies:
                    specs.append(run_spec(request, scene, goal, index, policy, seed=index))
    return specs, skipped


def run_id_of(request: RunRequest) -> str:
    if request.run_id:
        return request.run_id
    canonical = request.model_dump(mode="json", exclude={"run_id"})
    digest = hashlib.sha256(json.dumps(canonical, sort_keys=True).encode()).hexdigest()[:12]
    return f"run-{digest}"


def summary_json(summary: dict[str, dict[str, Cell]]) -> dict[str, dict[str, Any]]:
    return {label: {cat: vars(cell) for cat, cell in cells.items()} for label, cells in summary.items()}


def write_run_outputs(
    out_dir: Path, results: Sequence[EpisodeResult], title: str, max_steps: int
) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    ordered = sorted(results, key=lambda r: r.episode_key)
    with (out_dir / "results.jsonl").open("w") as handle:
        for result in ordered:
            handle.write(result.model_dump_json() + "\n")
    records = [r.model_dump(mode="json") for r in ordered]
    summary = summarise(records)
    as_json = summary_json(summary)
    (out_dir / "summary.json").write_text(json.dumps(as_json, indent=2))
    ended = format_outcomes(outcomes(records, max_steps))
    why = format_stop_reasons(stop_reasons(records))
    (out_dir / "table.md").write_text(
        f"{format_table(summary, title)}\nHow the episodes ended:\n\n{ended}\nWhy they stopped:\n\n{why}"
    )
    plot_summary(summary, out_dir / "sr_spl.png")
    return as_json


def plot_summary(summary: dict[str, dict[str, Cell]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(summary)
    sr = [summary[label]["all"].success_rate for label in labels]
    spl = [summary[label]["all"].spl for label in labels]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(labels) + 2), 3.2))
    xs = range(len(labels))
    ax.bar([x - 0.2 for x in xs], sr, width=0.4, label="SR")
    ax.bar([x + 0.2 for x in xs], spl, width=0.4, label="SPL")
    ax.set_xticks(list(xs), labels, rotation=20, ha="right")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.set_title("Success rate and SPL per policy")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
