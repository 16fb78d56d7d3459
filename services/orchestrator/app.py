"""HTTP edge of the orchestrator: evaluation runs, live episodes, frame upload, robot sessions.

``POST /v1/runs`` validates and queues a run in Redis (the same code as ``objnav eval``;
Habitat episodes come inline in ``RunRequest.episodes``, the server reads no file)
and lets this process's worker threads (``OBJNAV_ORCHESTRATOR_WORKERS``) take its
episodes, alongside any ``objnav worker`` processes on other machines.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack, contextmanager
from typing import Any

import httpx
import redis
from fastapi import APIRouter, FastAPI, Request

from objnav import keys
from objnav.clients.mapper import MapperClient
from objnav.contracts.common import ErrorResponse
from objnav.contracts.orchestrator import (
    DetectorKind,
    EpisodeResult,
    LiveEpisode,
    OrchestratorError,
    RunRequest,
    RunStatus,
)
from objnav.errors import ObjnavError
from objnav.service.app import create_service_app
from objnav.service.deps import EpisodeIdPath, JsonBody, RunIdPath, StoreDep
from objnav.service.frames import router as frames_router
from objnav.store import Store
from services.orchestrator.agent import AgentPorts
from services.orchestrator.agents import AgentSessions
from services.orchestrator.agents_api import router as agents_router
from services.orchestrator.core.summary import format_table, summarise
from services.orchestrator.evaluation import summary_json
from services.orchestrator.outputs import LIVE_PART, live_state, publish_live
from services.orchestrator.queue import RunQueue
from services.orchestrator.runs import queue_run, served_runs_to_resume, work_on
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.viewer.api import router as viewer_router
from services.orchestrator.wiring import agent_ports, sim_only

log = logging.getLogger("objnav.orchestrator")
VIEWER_MAPPER_TIMEOUT_S = 5.0
"""The viewer asks the mapper for a map picture; a slow mapper must not hold a page long."""
router = APIRouter(prefix="/v1", tags=["runs"])
_ERRORS: dict[int | str, dict[str, Any]] = {code: {"model": ErrorResponse} for code in (404, 422, 503)}


def _status(queue: RunQueue, config: dict[str, Any]) -> RunStatus:
    results = [EpisodeResult.model_validate(r) for r in queue.results()]
    summary = summarise([r.model_dump(mode="json") for r in results])
    return RunStatus(
        run_id=queue.run_id,
        total=int(config.get("total", len(results))),
        finished=len(results),
        remaining_in_queue=queue.remaining(),
        summary=summary_json(summary),
        table_md=format_table(summary) if results else "",
    )


@router.post("/runs", response_model=RunStatus, status_code=202, dependencies=[JsonBody], responses=_ERRORS)
def create_run(body: RunRequest, request: Request, store: StoreDep) -> RunStatus:
    """Queue a run (re-posting the same request resumes it) and start working on it.

    ``episodes`` (Habitat ObjectNav episodes, inline) are converted into their scenes by the
    simulator (which alone reads house data) and checked, all of them, before anything is queued."""
    settings: OrchestratorSettings = request.app.state.settings
    with sim_only(settings, in_process=False) as sim:
        queue, _, _ = queue_run(body, sim, store, out_dir=None, served=True)
    request.app.state.start_workers(queue.run_id)
    return _status(queue, store.get_json(queue.config_key))


@router.get("/runs/{run_id}", response_model=RunStatus, responses=_ERRORS)
def get_run(run_id: RunIdPath, store: StoreDep) -> RunStatus:
    """Progress and the partial Table 4.1 of a run."""
    queue = RunQueue(store, keys.check_id(run_id, "run id"))
    if not store.exists(queue.config_key):
        raise ObjnavError(OrchestratorError.RUN_NOT_FOUND, f"run {run_id!r} not found", run_id=run_id)
    return _status(queue, store.get_json(queue.config_key))


@router.get("/episodes/{episode_id}", response_model=LiveEpisode, responses=_ERRORS)
def get_episode(episode_id: EpisodeIdPath, store: StoreDep) -> LiveEpisode:
    """The live state of an episode being run (or recently run) by any worker."""
    key = keys.episode(episode_id, LIVE_PART)
    if not store.exists(key):
        raise ObjnavError(
            OrchestratorError.EPISODE_NOT_FOUND, f"episode {episode_id!r} not found", episode_id=episode_id
        )
    return LiveEpisode.model_validate(store.get_json(key))


def _resume_served_runs(store: Store, start_workers: Callable[[str], None]) -> None:
    """After a restart (a crash, ``kill -9``, ``objnav up``), go on with the runs posted here:
    finished episodes stay recorded; the one a dead worker of this machine held is redone."""
    try:
        runs = served_runs_to_resume(store)
    except (ObjnavError, redis.RedisError) as exc:  # Redis down: re-posting a run resumes it too
        log.warning("could not look for runs to resume: %s", exc)
        return
    for run_id in runs:
        log.info("resuming run %s", run_id)
        start_workers(run_id)


def create_app(
    settings: OrchestratorSettings,
    agent_ports_for: Callable[[DetectorKind], AgentPorts] | None = None,
) -> FastAPI:
    """``agent_ports_for``: the services robot sessions use (tests pass in-process clients);
    default: HTTP clients to the URLs of ``settings``."""

    @contextmanager
    def resources(app: FastAPI) -> Iterator[None]:
        with ExitStack() as stack:
            ports_for = agent_ports_for or stack.enter_context(agent_ports(settings, app.state.store))
            store = app.state.store
            app.state.agents = AgentSessions(
                ports_for,
                settings.max_agents,
                settings.agent_idle_s,
                on_step=lambda _, state, trajectory: publish_live(store, live_state(state, trajectory)),
            )
            viewer_http = stack.enter_context(
                httpx.Client(base_url=settings.mapper_url, timeout=VIEWER_MAPPER_TIMEOUT_S)
            )
            app.state.viewer_mapper = MapperClient(viewer_http)
            with _run_workers(app):
                yield

    @contextmanager
    def _run_workers(app: FastAPI) -> Iterator[None]:
        stop = threading.Event()
        pool = ThreadPoolExecutor(max_workers=settings.workers, thread_name_prefix="run-worker")
        active: set[str] = set()
        lock = threading.Lock()

        def start_workers(run_id: str) -> None:
            with lock:
                if run_id in active:
                    return
                active.add(run_id)
            for _ in range(settings.workers):
                pool.submit(_work, run_id)

        def _work(run_id: str) -> None:
            try:
                work_on(run_id, settings, app.state.store, False, settings.claim_idle_s, stop.is_set)
            except Exception:
                log.exception("worker on run %s failed", run_id)
            finally:
                with lock:
                    active.discard(run_id)

        app.state.start_workers = start_workers
        _resume_served_runs(app.state.store, start_workers)
        yield
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)

    return create_service_app(
        settings,
        title="objnav orchestrator",
        description="Runs episodes through the services; accepts frames from robots and recordings.",
        routers=[router, frames_router, agents_router, viewer_router],
        resources=resources,
    )
