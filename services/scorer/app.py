"""HTTP edge of the scorer service: validate, call the core, store, respond."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated

import httpx
from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from objnav.clients.base import auth_headers
from objnav.clients.detector import DetectorClient
from objnav.contracts.common import ErrorResponse
from objnav.contracts.scorer import (
    RESERVED_FORM_FIELDS,
    FrameInput,
    ScoreDescriptionsRequest,
    ScoreFramesResponse,
    ScoreFrontiersRequest,
    ScoreMode,
    ScoreOptions,
    ScorerError,
    ScoreResponse,
    UploadedImage,
)
from objnav.errors import ObjnavError
from objnav.service.app import create_service_app
from objnav.service.deps import JsonBody, require_media_type
from services.scorer import frames as frames_core
from services.scorer.cache import RedisScoreCache
from services.scorer.engine import ScorerEngine
from services.scorer.models import Models
from services.scorer.settings import ScorerSettings

ERRORS: dict[int | str, dict[str, object]] = {
    code: {"model": ErrorResponse} for code in (400, 404, 413, 415, 422, 503)
}
MultipartBody = require_media_type("multipart/form-data")
_FRAMES_BODY: dict[str, object] = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["goal"],
                    "properties": {
                        "goal": {"type": "string", "minLength": 1, "maxLength": 64},
                        "mode": {"type": "string", "enum": [m.value for m in ScoreMode]},
                        "model": {"type": "string"},
                        "labels": {"type": "string", "description": "repeatable, or comma-separated"},
                    },
                    # at least one group besides the options (else 422 NO_FRONTIERS)
                    "not": {"propertyNames": {"enum": sorted(RESERVED_FORM_FIELDS)}},
                    "additionalProperties": {
                        "description": "a group: image files (PNG/JPEG) and/or frame keys (text)",
                        "type": "array",
                        "minItems": 1,
                        "items": {"type": "string", "format": "binary"},
                    },
                }
            }
        },
    }
}


def get_engine(request: Request) -> ScorerEngine:
    engine: ScorerEngine = request.app.state.engine
    return engine


def get_detector(request: Request) -> DetectorClient:
    detector: DetectorClient = request.app.state.detector
    return detector


EngineDep = Annotated[ScorerEngine, Depends(get_engine)]
DetectorDep = Annotated[DetectorClient, Depends(get_detector)]

router = APIRouter(prefix="/v1/score", tags=["score"])


@router.post("/descriptions", response_model=ScoreResponse, responses=ERRORS, dependencies=[JsonBody])
def score_descriptions(body: ScoreDescriptionsRequest, engine: EngineDep) -> ScoreResponse:
    """Score frontiers given as object lists: the goal's probability and the distribution over labels."""
    return engine.score_descriptions(body)


@router.post("/frontiers", response_model=ScoreResponse, responses=ERRORS, dependencies=[JsonBody])
def score_frontiers(body: ScoreFrontiersRequest, engine: EngineDep, detector: DetectorDep) -> ScoreResponse:
    """Score frontiers given by their observation frame keys (detections from the detector service)."""
    return frames_core.score_frontiers(engine, detector, body)


async def _read_form(request: Request, max_files: int) -> tuple[ScoreOptions, dict[str, list[FrameInput]]]:
    try:
        form = await request.form(max_files=max_files, max_fields=max_files + 64)
    except StarletteHTTPException as exc:
        code = ScorerError.TOO_MANY_FILES if "files" in str(exc.detail).lower() else ScorerError.BAD_UPLOAD
        raise ObjnavError(code, f"multipart body refused: {exc.detail}") from None
    options: dict[str, list[str]] = {name: [] for name in RESERVED_FORM_FIELDS}
    groups: dict[str, list[FrameInput]] = {}
    for name, value in form.multi_items():
        if isinstance(value, UploadFile):
            if name in RESERVED_FORM_FIELDS:
                raise ObjnavError(ScorerError.BAD_UPLOAD, f"field {name!r} must be text, not a file")
            data = await value.read()
            groups.setdefault(name, []).append(
                UploadedImage(value.filename or name, data, value.content_type or "application/octet-stream")
            )
        elif name in RESERVED_FORM_FIELDS:
            options[name].append(value)
        else:
            groups.setdefault(name, []).append(value)  # a frame key
    await form.close()
    labels = [x.strip() for v in options["labels"] for x in v.split(",") if x.strip()] or None
    if options["labels"] and labels is None:
        labels = []
    try:
        parsed = ScoreOptions(
            goal=options["goal"][0] if options["goal"] else "",
            mode=options["mode"][0] if options["mode"] else None,
            model=options["model"][0] if options["model"] else None,
            labels=labels,
        )
    except ValueError as exc:
        raise ObjnavError(ScorerError.BAD_UPLOAD, f"bad form fields: {exc}".splitlines()[0]) from None
    return parsed, groups


@router.post(
    "/frames",
    response_model=ScoreFramesResponse,
    responses=ERRORS,
    dependencies=[MultipartBody],
    openapi_extra=_FRAMES_BODY,
)
async def score_frames(request: Request, engine: EngineDep, detector: DetectorDep) -> ScoreFramesResponse:
    """Offline analysis: multipart image files (or frame keys as text fields), grouped by field name.

    Fields ``goal`` (required), ``mode``, ``model`` and ``labels`` (repeatable or comma-separated) are
    options; every other field names a group: a file part is an image of it, a text part a frame key.
    """
    options, groups = await _read_form(request, engine.settings.max_files)
    return await run_in_threadpool(frames_core.score_frames, engine, detector, options, groups)


def create_app(settings: ScorerSettings, *, detector_http: httpx.Client | None = None) -> FastAPI:
    """The scorer app. ``detector_http`` replaces the HTTP client to ``settings.detector_url`` (tests)."""

    @contextmanager
    def resources(app: FastAPI) -> Iterator[None]:
        models = Models(settings)
        http = detector_http or httpx.Client(
            base_url=settings.detector_url,
            timeout=httpx.Timeout(settings.detector_timeout_s),
            headers=auth_headers(settings.api_token),
        )
        app.state.models = models
        app.state.detector = DetectorClient(http)
        app.state.engine = ScorerEngine(
            settings, models, RedisScoreCache(app.state.store, settings.score_cache_ttl_s)
        )
        models.start(background=settings.load_in_background)
        try:
            yield
        finally:
            if detector_http is None:
                http.close()

    def model_check(app: FastAPI) -> str | None:
        models: Models | None = getattr(app.state, "models", None)
        return "not started" if models is None else models.readiness()

    def info(app: FastAPI) -> dict[str, object]:
        models: Models | None = getattr(app.state, "models", None)
        facts: dict[str, object] = models.info() if models else {}
        facts["detector_url"] = settings.detector_url
        return facts

    return create_service_app(
        settings,
        title="objnav scorer",
        description="Language descriptions of frontiers and the language-model probability of the goal.",
        routers=[router],
        readiness_checks={"language_model": model_check},
        resources=resources,
        info=info,
    )
