"""HTTP edge of the planner service: validate, call the core, store, respond.

The map is read from Redis (the mapper's versioned hash) or sent inline; the
per-episode stuck state is JSON at ``keys.episode(episode_id, "planner")`` (see
:mod:`services.planner.state`). Distance fields are cached in process only, so any replica
can serve any step.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, FastAPI, Request, Response
from fastapi.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from objnav import keys
from objnav.contracts.common import ErrorResponse
from objnav.contracts.planner import (
    InlinePlanRequest,
    PlannerError,
    PlanRequest,
    PlanResponse,
)
from objnav.errors import CommonError, ObjnavError, parse_json_as
from objnav.service.app import create_service_app
from objnav.service.deps import EpisodeIdPath, JsonBody, StoreDep, media_type_of
from objnav.store import Store
from services.planner.core.cache import FieldCache
from services.planner.core.planner import Planner
from services.planner.planning import debug_picture, decode_inline_map, layout_of_array, plan_for_episode
from services.planner.settings import PlannerSettings
from services.planner.state import RedisStates, load_map

MULTIPART = "multipart/form-data"

ERRORS: dict[int | str, dict[str, object]] = {
    code: {"model": ErrorResponse} for code in (400, 404, 413, 415, 422, 503)
}


def _states(request: Request, store: Store) -> RedisStates:
    settings: PlannerSettings = request.app.state.settings
    return RedisStates(store, settings.update_attempts)


def _planner(request: Request) -> Planner:
    planner: Planner = request.app.state.planner
    return planner


router = APIRouter(prefix="/v1/plan", tags=["plan"])


@router.post("", response_model=PlanResponse, responses=ERRORS, dependencies=[JsonBody])
def plan(body: PlanRequest, request: Request, store: StoreDep) -> PlanResponse:
    """Next action for the episode's map in Redis."""
    keys.check_id(body.episode_id, "episode id")
    layout, version = load_map(store, body.episode_id)
    return plan_for_episode(_planner(request), layout, version, body, _states(request, store))


@router.post(
    "/inline",
    response_model=PlanResponse,
    responses=ERRORS,
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                MULTIPART: {
                    "schema": {
                        "type": "object",
                        "required": ["request", "map"],
                        "properties": {
                            "request": {
                                "$ref": "#/components/schemas/InlinePlanRequest",
                                "description": "InlinePlanRequest as JSON",
                            },
                            "map": {
                                "type": "string",
                                "format": "binary",
                                "description": "(3, N, N) bool array (objnav.encoding): obstacle, "
                                "explored, collision",
                            },
                        },
                    },
                    "encoding": {"request": {"contentType": "application/json"}},
                }
            },
        }
    },
)
async def plan_inline(request: Request, store: StoreDep) -> PlanResponse:
    """Next action for a map sent with the request (multipart: ``request`` JSON + ``map`` array)."""
    if media_type_of(request) != MULTIPART:
        raise ObjnavError(
            CommonError.UNSUPPORTED_MEDIA_TYPE,
            f"Content-Type must be {MULTIPART} with parts 'request' and 'map', "
            f"got {media_type_of(request) or 'none'}",
        )
    body, blob = await _read_parts(request, request.app.state.settings.max_body_bytes)
    parsed = parse_json_as(InlinePlanRequest, body, "invalid request part", unnamed="request")
    if parsed.episode_id is not None:
        keys.check_id(parsed.episode_id, "episode id")
    settings: PlannerSettings = request.app.state.settings
    layout = layout_of_array(decode_inline_map(blob, settings.max_array_bytes), parsed.cell_size_m)
    states = _states(request, store)
    return await run_in_threadpool(plan_for_episode, _planner(request), layout, None, parsed, states)


async def _read_parts(request: Request, max_part_bytes: int) -> tuple[bytes, bytes]:
    try:
        form = await request.form(max_part_size=max_part_bytes)
    except Exception as exc:  # the multipart parser raises several types on a broken body
        raise ObjnavError(CommonError.VALIDATION_ERROR, f"unreadable multipart body: {exc}") from None
    parts: dict[str, bytes] = {}
    for name in ("request", "map"):
        value: Any = form.get(name)
        if value is None:
            raise ObjnavError(CommonError.VALIDATION_ERROR, f"multipart part {name!r} is missing")
        parts[name] = await value.read() if isinstance(value, UploadFile) else str(value).encode()
    await form.close()
    return parts["request"], parts["map"]


@router.get(
    "/{episode_id}/debug.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}, **ERRORS},
)
def debug_png(episode_id: EpisodeIdPath, request: Request, store: StoreDep) -> Response:
    """The episode's last plan redrawn from the stored map: field, obstacles, path, goal, agent."""
    keys.check_id(episode_id, "episode id")
    states = _states(request, store)
    state = states.load(episode_id)
    if not state.last_request:
        raise ObjnavError(PlannerError.PLAN_NOT_FOUND, f"no plan was made for episode {episode_id!r} yet")
    layout, version = load_map(store, episode_id)
    png = debug_picture(_planner(request), layout, version, state)
    return Response(png, media_type="image/png")


@router.delete("/{episode_id}", status_code=204, response_class=Response, responses=ERRORS)
def reset(episode_id: EpisodeIdPath, request: Request, store: StoreDep) -> Response:
    """Forget the episode's stuck state (collision cells, replans) and its cached field."""
    keys.check_id(episode_id, "episode id")
    _states(request, store).drop(episode_id)
    if _planner(request).cache is not None:
        _planner(request).cache.drop(episode_id)  # type: ignore[union-attr]
    return Response(status_code=204)


def create_app(settings: PlannerSettings) -> FastAPI:
    app = create_service_app(
        settings,
        title="objnav planner",
        description="FMM local policy: from the layout map, the pose and a long-term goal to the action.",
        routers=[router],
        info=lambda app: {"cached_fields": len(app.state.planner.cache or ())},
    )
    app.state.planner = Planner(FieldCache(settings.cache_entries) if settings.cache_entries else None)
    _document_inline_request(app)
    return app


def _document_inline_request(app: FastAPI) -> None:
    """The ``request`` part of ``/v1/plan/inline`` is JSON: its schema joins the document's
    components (FastAPI lists only models it validates itself)."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = generate()
        extra = InlinePlanRequest.model_json_schema(ref_template="#/components/schemas/{model}")
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for name, definition in extra.pop("$defs", {}).items():
            components.setdefault(name, definition)
        components.setdefault("InlinePlanRequest", extra)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
