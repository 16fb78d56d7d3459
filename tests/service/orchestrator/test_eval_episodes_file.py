"""``objnav eval --episodes-file``: Habitat ObjectNav episodes of a Gibson training house, written
with ``write_habitat_episodes``, run exactly as given (in process, a real Redis, one worker), resumed,
and refused with typed errors naming the episode when they cannot run.

Kept cheap on purpose: one episode of 5 steps, nearest-frontier, ground-truth detection."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path
from typing import Any

import pytest
import redis

from objnav.cli import build_parser
from objnav.contracts.orchestrator import EpisodeResult
from objnav.contracts.sim import ScenePose
from services.sim.gibson.episodes import (
    GibsonEpisode,
    HouseTasks,
    generate_episodes,
    read_habitat_episodes,
    write_habitat_episodes,
)

HOUSE = "gibson:Allensville"
ARGS = ["--policy", "nearest-frontier", "--detector", "ground-truth", "--max-steps", "5", "--in-process"]


@pytest.fixture(scope="module")
def houses() -> HouseTasks:
    return HouseTasks()  # the data and scene folders the simulator itself uses (OBJNAV_SIM_GIBSON_*)


@pytest.fixture(scope="module")
def episode(houses: HouseTasks) -> GibsonEpisode:
    return generate_episodes([HOUSE], seed=11, per_house=1, houses=houses)[0]


@pytest.fixture
def env(redis_url: str, monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setenv("OBJNAV_ORCHESTRATOR_REDIS_URL", redis_url)  # the worker process inherits it
    return redis_url


def _eval(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    args = build_parser().parse_args(["eval", *argv])
    code = int(args.handler(args))
    return code, capsys.readouterr().err


def _run_keys(url: str) -> list[bytes]:
    client = redis.Redis.from_url(url)
    try:
        return sorted(client.keys("objnav:run*"))  # type: ignore[arg-type]
    finally:
        client.close()


def test_an_episode_file_runs_as_given_and_resumes(
    env: str, houses: HouseTasks, episode: GibsonEpisode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "val_episodes.json.gz"
    write_habitat_episodes(path, [episode], houses)
    given = read_habitat_episodes(path, houses)[0]  # the file's start, converted into the scene frame
    out = tmp_path / "eval"
    code, err = _eval(capsys, "--episodes-file", str(path), *ARGS, "--workers", "1", "--out", str(out))
    assert code == 0, err
    assert "1 episodes, 0 already finished, 1 queued" in err
    assert "/viewer/runs/run-" in err  # the run page
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 1
    result = EpisodeResult.model_validate_json(lines[0])
    assert result.failure_reason is None and 0 < result.steps <= 5
    assert (result.scene, result.goal, result.file_episode_id) == (HOUSE, episode.goal, "0")
    assert result.protocol == "gibson-semexp"
    # the simulator started exactly where the file says, in the same cell as the generated episode
    assert result.start_scene == ScenePose(
        x_m=given.start.x_m, y_m=given.start.y_m, yaw_rad=given.start.yaw_rad
    )
    frame = houses.get(HOUSE)[1].navgrid.frame
    assert frame.cell_of(result.start_scene.x_m, result.start_scene.y_m) == frame.cell_of(
        episode.start.x_m, episode.start.y_m
    )
    assert abs(math.remainder(result.start_scene.yaw_rad - episode.start.yaw_rad, 2 * math.pi)) < 1e-9
    assert result.episode_key == f"{HOUSE}/{episode.goal}/file-0/nearest-frontier/ground-truth"
    (episode_dir,) = (out / "episodes").iterdir()
    trajectory = json.loads((episode_dir / "trajectory.json").read_text())
    first = trajectory["poses"][0]  # the episode frame starts at the given start
    assert (first["x_m"], first["y_m"], first["heading_rad"]) == (0.0, 0.0, 0.0)
    assert len(trajectory["actions"]) == result.steps

    code, err = _eval(capsys, "--episodes-file", str(path), *ARGS, "--workers", "1", "--out", str(out))
    assert code == 0, err
    assert "1 episodes, 1 already finished, 0 queued" in err
    assert (out / "results.jsonl").read_text().splitlines() == lines
    # the same episodes in a plain JSON file are another file: another run
    plain = tmp_path / "val_episodes.json"
    plain.write_bytes(gzip.decompress(path.read_bytes()))
    code, err = _eval(
        capsys, "--episodes-file", str(plain), *ARGS, "--workers", "0", "--out", str(out), "--report"
    )
    assert code == 2 and "not found" in err


def _habitat(houses: HouseTasks, episode: GibsonEpisode, tmp_path: Path) -> dict[str, Any]:
    path = tmp_path / "one.json"
    write_habitat_episodes(path, [episode], houses)
    raw: dict[str, Any] = json.loads(path.read_text())["episodes"][0]
    return raw


def test_bad_files_are_refused_naming_the_episode_and_queue_nothing(
    env: str, houses: HouseTasks, episode: GibsonEpisode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = _habitat(houses, episode, tmp_path)
    absent_goal = "tv"  # Allensville holds none
    assert not houses.get(HOUSE)[0].category_grid(absent_goal).any()
    garbage = tmp_path / "garbage.json.gz"
    garbage.write_bytes(b"\x1f\x8b not gzip")
    source = "sha256:"  # the file's name and digest come first in every message about its episodes
    cases: dict[str, tuple[object, list[str]]] = {
        "garbage.json.gz": (None, ["GIBSON_EPISODE_INVALID: garbage.json.gz: not readable (gzip) JSON"]),
        "list.json": ([good], ['GIBSON_EPISODE_INVALID: list.json: expected {"episodes": [...]}']),
        "house.json": (
            {"episodes": [good, {**good, "episode_id": 1, "scene_id": "gibson_semantic/Atlantis.glb"}]},
            ["UNKNOWN_SCENE: house.json", source, "episode 1 (episode_id 1)", "Atlantis"],
        ),
        "floor.json": (
            {"episodes": [{**good, "start_position": [60.0, good["start_position"][1], 60.0]}]},
            [
                "GIBSON_EPISODE_INVALID: floor.json",
                "episode 0",
                "off the navigable floor of gibson:Allensville",
            ],
        ),
        "goal.json": (
            {"episodes": [{**good, "object_category": absent_goal, "object_id": 5}]},
            ["GIBSON_EPISODE_INVALID: goal.json", "episode 0", "holds no 'tv'"],
        ),
        "twice.json": (
            {"episodes": [good, good]},
            ["DUPLICATE_EPISODE: twice.json", "episode 1 (episode_id 0)"],
        ),
    }
    for name, (body, needles) in cases.items():
        path = tmp_path / name
        if body is not None:
            path.write_text(json.dumps(body))
        code, err = _eval(
            capsys, "--episodes-file", str(path), *ARGS, "--workers", "0", "--out", str(tmp_path)
        )
        assert code == 2, (name, err)
        assert all(needle in err for needle in needles), (name, err)
    code, err = _eval(
        capsys, "--episodes-file", str(tmp_path / "missing.json.gz"), *ARGS, "--out", str(tmp_path)
    )
    assert code == 2 and "missing.json.gz: not readable" in err
    code, err = _eval(capsys, *ARGS, "--out", str(tmp_path))
    assert code == 2 and "--scenes, --episodes-file" in err
    for flag, field in (("--max-steps", "max_steps"), ("--goal-min-frames", "goal_min_frames")):
        path = tmp_path / "floor.json"  # a readable file: the value is refused before anything is queued
        code, err = _eval(capsys, "--episodes-file", str(path), *ARGS, flag, "0", "--out", str(tmp_path))
        assert code == 2 and f"VALIDATION_ERROR: {field}: Input should be greater than or equal to 1" in err
    run = build_parser().parse_args(["run", "--goal-min-frames", "0", "--in-process", "--out", str(tmp_path)])
    assert int(run.handler(run)) == 2  # objnav run refuses it too, before any service is wired
    assert "objnav run: VALIDATION_ERROR: goal_min_frames" in capsys.readouterr().err
    assert _run_keys(env) == []  # nothing was queued


def _finished(episode: GibsonEpisode, start: ScenePose) -> EpisodeResult:
    return EpisodeResult(
        episode_key=f"{HOUSE}/{episode.goal}/file-0/nearest-frontier/ground-truth", episode_id="ep-elsewhere",
        scene=HOUSE, goal=episode.goal, episode_index=0, policy="nearest-frontier", detector="ground-truth",
        success=True, spl=0.5, dtg_m=0.0, steps=4, path_length_m=1.0, geodesic_start_m=0.5,
        wall_time_s=1.0, step_time_ms_median=100.0, protocol="gibson-semexp", start_scene=start,
        file_episode_id="0", goal_min_frames=2, max_steps=5, stop_rule="verified",
    )  # fmt: skip


def test_a_run_whose_redis_was_lost_is_restored_from_its_results_file(
    env: str, houses: HouseTasks, episode: GibsonEpisode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "val_episodes.json.gz"
    write_habitat_episodes(path, [episode], houses)
    given = read_habitat_episodes(path, houses)[0].start
    start = ScenePose(x_m=given.x_m, y_m=given.y_m, yaw_rad=given.yaw_rad)
    base = ["--episodes-file", str(path), *ARGS, "--workers", "0", "--out", str(tmp_path / "out")]

    # refused, naming the problem, before anything is queued or restored
    moved = tmp_path / "moved.jsonl"
    moved.write_text(_finished(episode, start.model_copy(update={"x_m": start.x_m + 0.5})).model_dump_json())
    foreign = tmp_path / "foreign.jsonl"
    other = _finished(episode, start).model_copy(update={"episode_key": "gibson:Cosmos/bed/file-0/x/y"})
    foreign.write_text(other.model_dump_json())
    older = tmp_path / "older.jsonl"  # written before goal_min_frames existed: went at first sight
    older.write_text(_finished(episode, start).model_copy(update={"goal_min_frames": None}).model_dump_json())
    longer = tmp_path / "longer.jsonl"  # ran with another step budget
    longer.write_text(_finished(episode, start).model_copy(update={"max_steps": 500}).model_dump_json())
    unverified = tmp_path / "unverified.jsonl"  # written before the verified stop: the planner's
    unverified.write_text(_finished(episode, start).model_copy(update={"stop_rule": None}).model_dump_json())
    broken = tmp_path / "broken.jsonl"
    broken.write_text(_finished(episode, start).model_dump_json() + '\n{"episode_key": "a"}\n')
    cases = {
        moved: ["RESTORE_MISMATCH", "started at"],
        foreign: ["RESTORE_MISMATCH", "gibson:Cosmos/bed/file-0/x/y", "not an episode of this run"],
        older: ["RESTORE_MISMATCH", "ran with goal_min_frames 1, this run with 2"],
        longer: ["RESTORE_MISMATCH", "ran with max_steps 500, this run with 5 (--max-steps)"],
        unverified: ["RESTORE_MISMATCH", "ran with stop rule planner, this run with verified (--stop-rule)"],
        broken: ["RESTORE_INVALID", "broken.jsonl line 2: not an episode result"],
        tmp_path / "none.jsonl": ["RESTORE_INVALID", "none.jsonl: no such file"],
    }
    for file, needles in cases.items():
        code, err = _eval(capsys, *base, "--restore", str(file))
        assert code == 2, err
        assert all(needle in err for needle in needles), (file.name, err)
    assert _run_keys(env) == []

    # restored: the episode counts as finished, nothing is queued, the outputs carry its result
    results = tmp_path / "results.jsonl"
    results.write_text(_finished(episode, start).model_dump_json() + "\n")
    code, err = _eval(capsys, *base, "--restore", str(results), "--run-id", "lost-redis")
    assert code == 0, err
    assert "1 episodes, 1 already finished, 0 queued" in err
    (line,) = (tmp_path / "out" / "results.jsonl").read_text().splitlines()
    assert EpisodeResult.model_validate_json(line) == _finished(episode, start)
    # restoring again changes nothing
    code, err = _eval(capsys, *base, "--restore", str(results), "--run-id", "lost-redis")
    assert code == 0 and "1 episodes, 1 already finished, 0 queued" in err
