"""``objnav eval --restore`` of a run whose results file holds an episode that could not start.

The worker records such an episode through the same ``episode_result`` as an episode that ran,
so its record carries an unknown distance to the goal (NaN, null in JSON), the run's
``goal_min_frames`` (default 2) and ``max_steps``; restoring the file must accept it, count it
as finished and queue nothing. The simulator's refusal to start is played by
``_RefusingStart`` (a fake: no procgen episode fails to start once it is queued)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from objnav.cli import build_parser
from objnav.contracts.orchestrator import EpisodeResult, EpisodeSpec
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from objnav.store import Store
from services.orchestrator import runs
from services.orchestrator.evaluation import write_run_outputs
from services.orchestrator.settings import OrchestratorSettings

ARGS = [
    "--scenes", "procgen:100000", "--goals", "bed", "--policy", "nearest-frontier",
    "--detector", "ground-truth", "--max-steps", "5", "--in-process", "--workers", "0",
]  # fmt: skip


class _RefusingStart:
    """Stands in for ``run_episode`` where the simulator refuses to create the episode."""

    def __call__(self, wired: object, spec: EpisodeSpec, *args: object, **kwargs: object) -> EpisodeResult:
        raise ObjnavError(SimError.NO_VALID_START, f"no valid start for {spec.goal} in {spec.scene}")


def _eval(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    args = build_parser().parse_args(["eval", *argv])
    code = int(args.handler(args))
    return code, capsys.readouterr().err


def test_a_run_with_an_episode_that_failed_to_start_is_restored(
    redis_url: str,
    store: Store,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("OBJNAV_ORCHESTRATOR_REDIS_URL", redis_url)
    out = tmp_path / "out"
    # queue the run (no workers), then work on it here with a simulator that refuses the start
    argv = ["eval", *ARGS, "--out", str(out), "--run-id", "refused"]
    request = runs._request(build_parser().parse_args(argv))
    with runs.sim_only(OrchestratorSettings(), True) as sim:
        queue, total, added = runs.queue_run(request, sim, store, out)
    assert (total, added) == (1, 1)
    monkeypatch.setattr(runs, "run_episode", _RefusingStart())
    runs.work_on("refused", OrchestratorSettings(), store, True, 60.0, lambda: False)
    (record,) = [EpisodeResult.model_validate(r) for r in queue.results()]
    assert record.failure_reason is not None and record.failure_reason.startswith("NO_VALID_START")
    assert (record.steps, record.success, record.goal_min_frames, record.max_steps) == (0, False, 2, 5)
    write_run_outputs(out, [record], "run refused", request.max_steps)

    # the run's Redis is lost; its results file brings the episode back, and nothing is queued
    store.redis.flushall()
    code, err = _eval(capsys, *ARGS, "--out", str(tmp_path / "again"), "--run-id", "refused",
                      "--restore", str(out / "results.jsonl"))  # fmt: skip
    assert code == 0, err
    assert "1 episodes, 1 already finished, 0 queued" in err
    (line,) = (tmp_path / "again" / "results.jsonl").read_text().splitlines()
    restored = EpisodeResult.model_validate_json(line)
    assert math.isnan(restored.dtg_m)  # written as null (unknown: no metrics), read back as NaN
    assert restored.model_dump_json() == record.model_dump_json()
