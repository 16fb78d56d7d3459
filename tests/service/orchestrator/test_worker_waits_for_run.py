"""``objnav eval`` starts its workers before it queues the run: a worker waits for a run that is
not queued yet (building its ports meanwhile), runs it once it is, gives up after its wait, and is
stopped when the queueing fails."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from objnav.cli import build_parser
from objnav.contracts.orchestrator import DetectorKind, EpisodeResult, EpisodeSpec
from objnav.store import Store
from services.orchestrator import runs
from services.orchestrator.core.results import not_started_result
from services.orchestrator.queue import RunQueue
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import sim_only

ARGS = [
    "--scenes", "procgen:100000", "--goals", "bed", "--policy", "nearest-frontier",
    "--detector", "ground-truth", "--max-steps", "5", "--in-process",
]  # fmt: skip


class _Ports:
    """Stands in for the wiring: counts how often ports were built, for which detector."""

    def __init__(self) -> None:
        self.built: list[DetectorKind] = []

    @contextmanager
    def __call__(self, detector: DetectorKind, in_process: bool, settings: object) -> Iterator[object]:
        self.built.append(detector)
        yield object()


def _quick_episode(wired: object, spec: EpisodeSpec, *args: object, **kwargs: object) -> EpisodeResult:
    return not_started_result(spec, "stands in for an episode")


def _request(run_id: str, *extra: str) -> Any:
    return runs._request(build_parser().parse_args(["eval", *ARGS, *extra, "--out", "x", "--run-id", run_id]))


def test_a_run_is_seen_as_queued_only_once_every_episode_is_in(store: Store) -> None:
    queue = RunQueue(store, "in-full")
    seen_while_adding: list[bool] = []

    def specs() -> Iterator[dict[str, object]]:
        for i in range(3):
            seen_while_adding.append(queue.is_queued())
            yield {"episode_key": f"procgen:{i}/bed/0/nearest-frontier"}

    assert not queue.is_queued()
    assert queue.enqueue(specs(), {"total": 3}) == 3
    assert seen_while_adding == [False, False, False] and queue.is_queued()


def test_a_worker_started_before_its_run_waits_builds_its_ports_and_runs_it(
    redis_url: str, store: Store, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OBJNAV_ORCHESTRATOR_REDIS_URL", redis_url)
    ports = _Ports()
    monkeypatch.setattr(runs, "_wiring", ports)
    monkeypatch.setattr(runs, "run_episode", _quick_episode)
    codes: list[int] = []
    worker = threading.Thread(
        target=lambda: codes.append(
            runs.run_worker(
                "early", True, False, 60.0, wait_for_run_s=60.0, detector=DetectorKind.GROUND_TRUTH
            )
        )
    )
    worker.start()
    time.sleep(1.0)
    assert worker.is_alive() and ports.built == [DetectorKind.GROUND_TRUTH]  # waiting, ports ready
    with sim_only(OrchestratorSettings(), True) as sim:
        queue, total, added = runs.queue_run(_request("early"), sim, store, tmp_path)
    worker.join(timeout=60)
    assert codes == [0] and (total, added) == (1, 1)
    assert len(queue.finished_keys()) == 1 and ports.built == [DetectorKind.GROUND_TRUTH]  # built once


def test_a_worker_whose_run_is_never_queued_gives_up_after_its_wait(
    redis_url: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("OBJNAV_ORCHESTRATOR_REDIS_URL", redis_url)
    monkeypatch.setattr(runs, "_wiring", _Ports())
    assert runs.run_worker("never", True, False, 60.0, wait_for_run_s=0.5) == 1
    assert "run never is not queued (waited 0.5 s)" in capsys.readouterr().err
    assert runs.run_worker("never", True, False, 60.0) == 1  # no wait: said at once, no Redis error
    assert "run never is not queued (waited 0 s)" in capsys.readouterr().err


def test_eval_stops_the_workers_it_started_when_the_run_cannot_be_queued(
    redis_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("OBJNAV_ORCHESTRATOR_REDIS_URL", redis_url)
    started: list[subprocess.Popen[bytes]] = []

    def spawn(*args: object) -> subprocess.Popen[bytes]:
        started.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"]))
        return started[-1]

    monkeypatch.setattr(runs, "_spawn_worker", spawn)
    argv = ["eval", *ARGS, "--workers", "2", "--out", str(tmp_path / "out")]
    argv[argv.index("procgen:100000")] = "gibson:NotAHouse"
    args = build_parser().parse_args(argv)
    assert args.handler(args) != 0
    assert "UNKNOWN_SCENE" in capsys.readouterr().err
    assert len(started) == 2 and all(p.poll() is not None for p in started)  # stopped, not left waiting
