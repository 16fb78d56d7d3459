"""``/viewer``: live episodes and runs in a browser (static pages in the package, no CDN).

The episode loop only writes its live state to the store after each step (and its trajectory
once at the end); everything here reads it, so a viewer never slows an episode. Pages get
data from JSON routes and server-sent events; an error reaches the browser as the typed JSON
body every route answers with, never as a stack trace.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator
from importlib import resources
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, Response, StreamingResponse

from objnav import keys
from objnav.clients.mapper import MapperClient
from objnav.contracts.common import ErrorResponse
from objnav.contracts.orchestrator import EpisodeResult, OrchestratorError
from objnav.errors import CommonError, KeyNotFoundError, ObjnavError
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from objnav.service.deps import EpisodeIdPath, RunIdPath, StoreDep
from objnav.store import Store
from services.orchestrator.outputs import LIVE_PART, TRAJECTORY_PART
from services.orchestrator.queue import RunQueue
from services.orchestrator.viewer.render import frame_picture, map_picture, png

router = APIRouter(prefix="/viewer", tags=["viewer"])
_ERRORS: dict[int | str, dict[str, Any]] = {code: {"model": ErrorResponse} for code in (404, 422, 503)}
PAGES = {"index": "index.html", "episode": "episode.html", "run": "run.html"}
ASSETS = {"viewer.js": "text/javascript", "viewer.css": "text/css"}
POLL_S = 0.2
"""How often an event stream looks for a new step (the loop publishes once per step)."""
KEEPALIVE_S = 15.0
MAX_STREAM_S = 3600.0
MAX_LISTED = 200


def _static(name: str) -> str:
    return resources.files("services.orchestrator.viewer").joinpath("static", name).read_text()


def get_mapper(request: Request) -> MapperClient:
    mapper: MapperClient = request.app.state.viewer_mapper
    return mapper


MapperDep = Annotated[MapperClient, Depends(get_mapper)]


def _not_found(episode_id: str, what: str) -> ObjnavError:
    return ObjnavError(
        OrchestratorError.EPISODE_NOT_FOUND,
        f"no {what} for episode {episode_id!r} (unknown, not started, or expired)",
        episode_id=episode_id,
    )


def _json(store: Store, episode_id: str, part: str, what: str) -> Any:
    try:
        return store.get_json(keys.episode(episode_id, part))
    except KeyNotFoundError:
        raise _not_found(episode_id, what) from None


# -- pages ------------------------------------------------------------------------
@router.get("", response_class=HTMLResponse, include_in_schema=False)
def index_page() -> HTMLResponse:
    return HTMLResponse(_static(PAGES["index"]))


@router.get("/episodes/{episode_id}", response_class=HTMLResponse, include_in_schema=False)
def episode_page(episode_id: str) -> HTMLResponse:
    keys.check_id(episode_id, "episode id")
    return HTMLResponse(_static(PAGES["episode"]))


@router.get("/runs/{run_id}", response_class=HTMLResponse, include_in_schema=False)
def run_page(run_id: str) -> HTMLResponse:
    keys.check_id(run_id, "run id")
    return HTMLResponse(_static(PAGES["run"]))


@router.get("/static/{name}", include_in_schema=False)
def asset(name: str) -> Response:
    if name not in ASSETS:
        raise ObjnavError(CommonError.NOT_FOUND, f"no viewer asset {name!r}", name=name)
    return Response(_static(name), media_type=ASSETS[name])


# -- data -------------------------------------------------------------------------
@router.get("/api/episodes", responses=_ERRORS)
def live_episodes(store: StoreDep) -> list[dict[str, Any]]:
    """Episodes with a live state in the store (newest first, at most 200)."""
    found = store.keys_matching(f"{keys.PREFIX}:episode:*:{LIVE_PART}", MAX_LISTED)
    listed = []
    for key in found:
        try:
            live = store.get_json(key)
        except KeyNotFoundError:  # expired between the scan and the read
            continue
        listed.append({k: live.get(k) for k in ("episode_id", "step", "done", "updated_at_s", "spec")})
    return sorted(listed, key=lambda e: -(e.get("updated_at_s") or 0.0))


@router.get("/episodes/{episode_id}/live", responses=_ERRORS)
def live(episode_id: EpisodeIdPath, store: StoreDep) -> Any:
    return _json(store, episode_id, LIVE_PART, "live state")


@router.get("/episodes/{episode_id}/trajectory", responses=_ERRORS)
def trajectory(episode_id: EpisodeIdPath, store: StoreDep) -> Any:
    """The recorded trajectory of a finished episode (poses, actions, decisions, detections)."""
    return _json(store, episode_id, TRAJECTORY_PART, "recorded trajectory")


@router.get("/episodes/{episode_id}/events", responses=_ERRORS)
async def events(episode_id: EpisodeIdPath, request: Request, store: StoreDep) -> StreamingResponse:
    """Server-sent events: one ``data:`` line (the live state) per new step, ``event: end`` when
    the episode is done. Waits for an episode that has not started yet."""
    key = keys.episode(episode_id, LIVE_PART)

    async def stream() -> AsyncIterator[str]:
        started = sent_at = time.monotonic()
        last: tuple[Any, ...] | None = None
        while time.monotonic() - started < MAX_STREAM_S and not await request.is_disconnected():
            try:
                state = await run_in_threadpool(_read_or_none, store, key)
            except ObjnavError as exc:
                yield _event("problem", {"code": exc.code, "message": exc.message})
                state = None
            if (
                state is not None
                and (state.get("step"), state.get("done"), state.get("updated_at_s")) != last
            ):
                last = (state.get("step"), state.get("done"), state.get("updated_at_s"))
                yield f"data: {json.dumps(state)}\n\n"
                sent_at = time.monotonic()
                if state.get("done"):
                    yield _event("end", {"episode_id": episode_id})
                    return
            elif time.monotonic() - sent_at > KEEPALIVE_S:
                yield ": keepalive\n\n"
                sent_at = time.monotonic()
            await asyncio.sleep(POLL_S)

    headers = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
    return StreamingResponse(stream(), media_type="text/event-stream", headers=headers)


def _read_or_none(store: Store, key: str) -> Any:
    try:
        return store.get_json(key)
    except KeyNotFoundError:
        return None


def _event(name: str, body: dict[str, Any]) -> str:
    return f"event: {name}\ndata: {json.dumps(body)}\n\n"


def _at_step(episode_id: str, store: Store, step: int | None) -> dict[str, Any]:
    """What the pictures of ``step`` need: the live state (step None), or the recorded one."""
    if step is None:
        state: dict[str, Any] = _json(store, episode_id, LIVE_PART, "live state")
        return state
    recorded = _json(store, episode_id, TRAJECTORY_PART, "recorded trajectory")
    frame_keys = recorded["frame_keys"]
    if not 0 <= step < len(frame_keys):
        raise ObjnavError(
            CommonError.VALIDATION_ERROR,
            f"step {step} is outside the recording (0..{len(frame_keys) - 1})",
            step=step,
        )
    frame_key = frame_keys[step]
    decisions = [d for d in recorded["decisions"] if d.get("step", 0) <= step]
    goals = recorded["goals"]
    return {
        "frame_key": frame_key,
        "detections": recorded["detections"].get(frame_key, []),
        "path_xy_m": [(p["x_m"], p["y_m"]) for p in recorded["poses"][: step + 1]],
        "decision": decisions[-1] if decisions else None,
        "current_goal": goals[step] if step < len(goals) else None,
    }


@router.get("/episodes/{episode_id}/frame.png", response_class=Response, responses=_ERRORS)
def frame_png(
    episode_id: EpisodeIdPath, store: StoreDep, step: Annotated[int | None, Query(ge=0, le=5000)] = None
) -> Response:
    """The RGB frame of the live step (or of ``step`` of the recording) with its detections."""
    state = _at_step(episode_id, store, step)
    if not state.get("frame_key"):
        raise _not_found(episode_id, "frame yet")
    rgb = store.get_frame(state["frame_key"], ["rgb"])["rgb"]
    return Response(png(frame_picture(rgb, state["detections"])), media_type="image/png")  # type: ignore[arg-type]


@router.get("/episodes/{episode_id}/map.png", response_class=Response, responses=_ERRORS)
def map_png(
    episode_id: EpisodeIdPath,
    store: StoreDep,
    mapper: MapperDep,
    step: Annotated[int | None, Query(ge=0, le=5000)] = None,
) -> Response:
    """The agent's map (the latest one, also for a recorded step), path, frontiers and goal."""
    state = _at_step(episode_id, store, step)
    layout: LayoutMap | None
    try:
        layout = mapper.layout_map(episode_id)
    except ObjnavError:  # no map (yet, or the mapper is away): draw the path and frontiers alone
        layout = None
    image = map_picture(layout, state["path_xy_m"], state["decision"], state["current_goal"], MapGeometry())
    return Response(png(image), media_type="image/png")


@router.get("/runs/{run_id}/episodes", responses=_ERRORS)
def run_episodes(run_id: RunIdPath, store: StoreDep) -> list[dict[str, Any]]:
    """The finished episodes of a run (what its page lists, each linking to its replay)."""
    queue = RunQueue(store, keys.check_id(run_id, "run id"))
    if not store.exists(queue.config_key):
        raise ObjnavError(OrchestratorError.RUN_NOT_FOUND, f"run {run_id!r} not found", run_id=run_id)
    fields = ("episode_key", "episode_id", "policy", "goal", "scene", "success", "spl", "dtg_m", "steps")
    results = [EpisodeResult.model_validate(r).model_dump(mode="json") for r in queue.results()]
    return sorted(
        ({k: r[k] for k in fields} | {"failure_reason": r["failure_reason"]} for r in results),
        key=lambda r: str(r["episode_key"]),
    )
