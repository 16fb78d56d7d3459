"""``objnav eval`` and ``objnav worker``: a run queued in Redis, run by any number of workers."""

from __future__ import annotations

import argparse
import hashlib
import logging
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, ExitStack
from pathlib import Path
from typing import Any

import psutil
from pydantic import ValidationError

from objnav.cli_errors import refused
from objnav.contracts.gibson import GibsonError
from objnav.contracts.orchestrator import (
    DetectorKind,
    EpisodeResult,
    EpisodeSpec,
    Policy,
    RunRequest,
    StopRule,
)
from objnav.errors import InvalidValueError, ObjnavError
from objnav.habitat_file import parse_habitat_json, read_habitat_bytes
from objnav.store import Store, connect
from services.orchestrator.core.results import not_started_result
from services.orchestrator.evaluation import (
    EpisodeReader,
    GivenEpisode,
    expand,
    run_id_of,
    write_run_outputs,
)
from services.orchestrator.outputs import run_episode
from services.orchestrator.ports import SimPort
from services.orchestrator.queue import Job, RunQueue, active_runs
from services.orchestrator.restore import check_restored, read_results
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import Wired, http_ports, local_ports, sim_only

log = logging.getLogger("objnav.orchestrator")
HEARTBEAT_STEPS = 10
POLL_S = 1.0
PROGRESS_POLL_S = 0.2
"""How often ``objnav eval`` looks for new results (one HLEN): the run ends within this of its
last episode (it waited up to a second before, a few percent of a short benchmark's time)."""


def _store(settings: OrchestratorSettings) -> Store:
    return Store(connect(settings.redis_url, settings.redis_timeout_s), settings.episode_ttl_s)


def _request(args: argparse.Namespace) -> RunRequest:
    """The run the command line asks for; a value outside the contract is a VALIDATION_ERROR."""
    episodes, source = read_episodes_file(args.episodes_file) if args.episodes_file else (None, None)
    try:
        return RunRequest(
            scenes=args.scenes,
            goals=args.goals,
            episodes_per_goal=args.episodes_per_goal,
            episodes=episodes,
            episodes_source=source,
            policies=[Policy(p) for p in (args.policies or [Policy.LLM_FRONTIER.value])],
            detector=DetectorKind(args.detector),
            max_steps=args.max_steps,
            goal_min_frames=args.goal_min_frames,
            stop_rule=StopRule(args.stop_rule),
            run_id=args.run_id,
        )
    except ValidationError as exc:
        raise InvalidValueError(exc) from None


def read_episodes_file(path: Path) -> tuple[list[dict[str, Any]], str]:
    """The unconverted episodes of a Habitat ObjectNav file (gzip or plain JSON) and its source
    ``'<name> sha256:<hex>'``, which enters the run id: re-running the same file continues the run."""
    raw = read_habitat_bytes(path)
    episodes = parse_habitat_json(raw, path.name)
    for i, episode in enumerate(episodes):
        if not isinstance(episode, dict):
            raise ObjnavError(
                GibsonError.GIBSON_EPISODE_INVALID, f"{path.name} episode {i}: not a JSON object"
            )
    return episodes, f"{path.name} sha256:{hashlib.sha256(raw).hexdigest()}"


def habitat_reader(sim: SimPort) -> EpisodeReader:
    """Habitat ObjectNav episodes converted into the scene frame by the simulator, which alone
    reads house data (and checks each start again when it runs)."""

    def read(raw: Any, where: str) -> GivenEpisode:
        episode = sim.convert_habitat_episode(raw, where)
        return GivenEpisode(episode.scene, episode.goal, episode.start_scene, episode.episode_index)

    return read


def queue_run(
    request: RunRequest,
    sim: SimPort,
    store: Store,
    out_dir: Path | None,
    read_episode: EpisodeReader | None = None,
    restored: list[EpisodeResult] | None = None,
    served: bool = False,
) -> tuple[RunQueue, int, int]:
    """Validate and queue a run; returns the queue, its total episodes and how many were added.
    Nothing is queued unless every episode is valid; ``restored`` results (checked against the
    run's episodes first) count as finished and are not queued. ``served``: the run was posted to
    the orchestrator service, whose workers run it and take it up again when it restarts."""
    cache: dict[str, list[str]] = {}

    def goals_in(scene: str) -> list[str]:
        if scene not in cache:
            cache[scene] = list(sim.scene(scene).goal_categories)
        return cache[scene]

    if request.episodes and read_episode is None:
        read_episode = habitat_reader(sim)
    specs, skipped = expand(request, goals_in, read_episode)
    if skipped:
        log.info("skipped %d episodes whose goal is absent from their scene", skipped)
    queue = RunQueue(store, run_id_of(request))
    if restored:
        checked = check_restored(restored, specs)
        added_back = queue.restore(r.model_dump(mode="json") for r in checked)
        already = len(checked) - added_back
        log.info("restored %d finished episodes (%d were already recorded)", added_back, already)
    config = {
        "request": request.model_dump(mode="json"),
        "out": str(out_dir.resolve()) if out_dir else None,
        "total": len(specs),
        "skipped": skipped,
        "served": served,
    }
    jobs = [{"episode_key": s.episode_key, "spec": s.model_dump(mode="json")} for s in specs]
    added = queue.enqueue(jobs, config)
    return queue, len(specs), added


def served_runs_to_resume(store: Store) -> list[str]:
    """Active runs posted to the orchestrator service with episodes left: what a restarted
    orchestrator goes on with (``objnav eval`` runs have their own workers)."""
    resume = []
    for run_id in active_runs(store.redis):
        queue = RunQueue(store, run_id)
        served = store.exists(queue.config_key) and store.get_json(queue.config_key).get("served")
        if served and queue.remaining() > 0:
            resume.append(run_id)
    return resume


def run_page_url(settings: OrchestratorSettings, run_id: str) -> str:
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    return f"http://{host}:{settings.resolved_port()}/viewer/runs/{run_id}"


def run_evaluation(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    settings = OrchestratorSettings()
    if not args.scenes and not args.episodes_file:
        print("objnav eval: give --scenes, --episodes-file, or both", file=sys.stderr)
        return 2
    try:
        request = _request(args)
    except ObjnavError as exc:
        return refused("objnav eval", exc)
    store = _store(settings)
    if args.report:
        return _report(RunQueue(store, run_id_of(request)), args.out)
    # The workers start first and wait for the run: their start (imports, in process the models)
    # overlaps the queueing, which builds every scene once (about a second a procedural house).
    run_id = run_id_of(request)
    workers = [
        _spawn_worker(run_id, args.in_process, args.claim_idle_s, request.detector)
        for _ in range(max(0, args.workers))
    ]
    try:
        restored = read_results(args.restore) if args.restore else None
        with sim_only(settings, args.in_process) as sim:
            queue, total, added = queue_run(request, sim, store, args.out, restored=restored)
    except BaseException as exc:
        _stop_workers(workers)
        if isinstance(exc, ObjnavError):
            return refused("objnav eval", exc)
        raise
    done_before = len(queue.finished_keys())
    print(
        f"run {queue.run_id}: {total} episodes, {done_before} already finished, {added} queued",
        file=sys.stderr,
    )
    print(
        f"viewer (with the orchestrator service running): {run_page_url(settings, queue.run_id)}",
        file=sys.stderr,
    )
    bar = tqdm(total=total, initial=min(done_before, total), unit="episode", file=sys.stderr)
    try:
        shown = -1
        while True:
            finished = queue.finished_count()
            if finished != shown:  # read the results only when one was added
                results = [EpisodeResult.model_validate(r) for r in queue.results()]
                bar.n = shown = len(results)
                bar.set_postfix_str(_running_sr(results), refresh=True)
            if finished >= total:
                break
            if workers and all(w.poll() is not None for w in workers):
                print("objnav eval: every worker exited before the run finished", file=sys.stderr)
                break
            time.sleep(PROGRESS_POLL_S)
    finally:
        bar.close()
        _stop_workers(workers)
    results = [EpisodeResult.model_validate(r) for r in queue.results()]
    write_run_outputs(args.out, results, f"run {queue.run_id}", request.max_steps)
    print((args.out / "table.md").read_text())
    print(f"results: {args.out.resolve()}/ (results.jsonl, summary.json, table.md, sr_spl.png)")
    return 0 if len(results) >= total else 1


def _report(queue: RunQueue, out: Path) -> int:
    if not queue.store.exists(queue.config_key):
        print(f"objnav eval: run {queue.run_id} not found", file=sys.stderr)
        return 2
    config = queue.store.get_json(queue.config_key)
    results = [EpisodeResult.model_validate(r) for r in queue.results()]
    max_steps = int(config.get("request", {}).get("max_steps", RunRequest.model_fields["max_steps"].default))
    title = f"run {queue.run_id} ({len(results)} of {config.get('total')} episodes)"
    write_run_outputs(out, results, title, max_steps)
    print((out / "table.md").read_text())
    return 0


def _running_sr(results: list[EpisodeResult]) -> str:
    by_policy: dict[str, list[bool]] = {}
    for result in results:
        if not result.failure_reason:
            by_policy.setdefault(result.policy.value, []).append(result.success)
    return ", ".join(f"{p} SR {sum(v) / len(v):.2f}" for p, v in sorted(by_policy.items()))


WORKER_WAIT_FOR_RUN_S = 3600.0
"""How long a worker ``objnav eval`` starts waits for the run it queues (it stops them if queueing fails)."""


def _spawn_worker(
    run_id: str, in_process: bool, claim_idle_s: float, detector: DetectorKind
) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "objnav", "worker", "--run-id", run_id, "--claim-idle-s", str(claim_idle_s)]
    cmd += ["--wait-for-run-s", str(WORKER_WAIT_FOR_RUN_S), "--detector", detector.value]
    if in_process:
        cmd.append("--in-process")
    return subprocess.Popen(cmd, env=dict(os.environ), stdin=subprocess.DEVNULL)


def _stop_workers(workers: list[subprocess.Popen[bytes]]) -> None:
    for worker in workers:
        if worker.poll() is None:
            worker.terminate()
            worker.wait(timeout=30)


def _episode_dir(out: str | None, episode_key: str) -> Path | None:
    return Path(out) / "episodes" / re.sub(r"[^A-Za-z0-9._-]+", "_", episode_key) if out else None


def run_worker(
    run_id: str | None,
    in_process: bool,
    forever: bool,
    claim_idle_s: float,
    wait_for_run_s: float = 0.0,
    detector: DetectorKind | None = None,
) -> int:
    """Work on one run, or (no run id) on every active run, waiting for new ones if ``forever``.

    ``wait_for_run_s``: a run not queued yet is waited for this long (``objnav eval`` starts its
    workers before it queues the run, so that their start overlaps the queueing); ``detector``: the
    ports of this detector are built (in process: the models loaded) before the first episode."""
    settings = OrchestratorSettings()
    store = _store(settings)
    if run_id is not None:
        with ExitStack() as stack:
            wired: dict[DetectorKind, Wired] = {}
            if detector is not None:
                wired[detector] = stack.enter_context(_wiring(detector, in_process, settings))
            if not _wait_for_run(RunQueue(store, run_id), wait_for_run_s):
                print(
                    f"objnav worker: run {run_id} is not queued (waited {wait_for_run_s:g} s)",
                    file=sys.stderr,
                )
                return 1
            work_on(run_id, settings, store, in_process, claim_idle_s, lambda: False, forever, wired)
        return 0
    while True:
        runs = active_runs(store.redis)
        for active in runs:
            work_on(active, settings, store, in_process, claim_idle_s, lambda: False)
            RunQueue(store, active).retire_if_done()
        if not forever and not active_runs(store.redis):
            return 0
        if not runs:
            time.sleep(POLL_S)


def consumer_name() -> str:
    """``<host>-<pid>-<thread>``: unique per worker thread, and tells the worker's process."""
    return f"{socket.gethostname()}-{os.getpid()}-{threading.get_ident()}"


def consumer_is_gone(name: str) -> bool:
    """True for a consumer of this machine whose process has exited (killed, crashed, restarted):
    its episodes can be taken over at once. Other machines' consumers are never judged here."""
    parts = name.rsplit("-", 2)
    if len(parts) != 3 or parts[0] != socket.gethostname() or not parts[1].isdigit():
        return False
    return not psutil.pid_exists(int(parts[1]))


def _wait_for_run(queue: RunQueue, timeout_s: float) -> bool:
    """Whether the run is queued, waiting up to ``timeout_s`` for it (0: only look)."""
    deadline = time.monotonic() + timeout_s
    while not queue.is_queued():
        if time.monotonic() >= deadline:
            return False
        time.sleep(PROGRESS_POLL_S)
    return True


def _wiring(
    detector: DetectorKind, in_process: bool, settings: OrchestratorSettings
) -> AbstractContextManager[Wired]:
    return local_ports(detector) if in_process else http_ports(settings, detector)


def work_on(
    run_id: str,
    settings: OrchestratorSettings,
    store: Store,
    in_process: bool,
    claim_idle_s: float,
    stopping: Callable[[], bool],
    forever: bool = False,
    wired: dict[DetectorKind, Wired] | None = None,
) -> None:
    """Take the run's episodes until none is left (or ``stopping()``), recording each result once.
    ``wired``: ports built already, by detector (the caller closes them)."""
    queue = RunQueue(store, run_id)
    consumer = consumer_name()
    config: dict[str, Any] = store.get_json(queue.config_key) if store.exists(queue.config_key) else {}
    with ExitStack() as stack:
        wired = dict(wired or {})
        while not stopping():
            job = queue.take(consumer, 1000, int(claim_idle_s * 1000), is_gone=consumer_is_gone)
            if job is None:
                if not forever and queue.remaining() == 0:
                    return
                continue
            spec = EpisodeSpec.model_validate(job.spec["spec"])
            if spec.detector not in wired:
                wired[spec.detector] = stack.enter_context(_wiring(spec.detector, in_process, settings))
            result = _run_job(queue, job, wired[spec.detector], spec, consumer, config.get("out"))
            queue.finish(job, result.model_dump(mode="json"))


def _run_job(
    queue: RunQueue, job: Job, wired: Wired, spec: EpisodeSpec, consumer: str, out: str | None
) -> EpisodeResult:
    def heartbeat(state: Any, _: Any) -> None:
        if state.step.step % HEARTBEAT_STEPS == 0:
            queue.heartbeat(job, consumer)

    try:
        return run_episode(
            wired, spec, _episode_dir(out, job.episode_key), animate=False, extra_hook=heartbeat
        )
    except ObjnavError as exc:  # the episode could not start (e.g. its goal is absent): say why
        return not_started_result(spec, f"{exc.code}: {exc.message}")
