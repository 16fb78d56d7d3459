"""HTTP edge of the detector service: validate, call the runner, respond.

Routes: ``POST /v1/detect`` (JSON ``{frame_key}`` or a PNG/JPEG body),
``POST /v1/detect/batch`` (``{frame_keys}``), ``GET /v1/model``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated

from fastapi import APIRouter, Depends, FastAPI, Request, Response
from fastapi.concurrency import run_in_threadpool

from objnav.contracts.common import ErrorResponse
from objnav.contracts.detector import DetectBatchRequest, DetectBatchResponse, DetectRequest, DetectResponse
from objnav.contracts.detector import ModelInfo as ModelInfoModel
from objnav.errors import CommonError, ObjnavError, parse_json_as
from objnav.service.app import create_service_app
from objnav.service.deps import JsonBody, media_type_of
from objnav.store import Store
from services.detector.backends import make_backend
from services.detector.cache import RedisDetectionCache
from services.detector.core.backend import Backend, WeightsError
from services.detector.core.images import IMAGE_MEDIA_TYPES
from services.detector.info import model_info
from services.detector.runner import DetectionRunner
from services.detector.settings import DetectorSettings

log = logging.getLogger("objnav.detector")
JSON = "application/json"
_ERRORS: dict[int | str, dict[str, object]] = {
    code: {"model": ErrorResponse} for code in (404, 413, 415, 422, 503)
}
_DETECT_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            JSON: {"schema": DetectRequest.model_json_schema()},
            "image/png": {"schema": {"type": "string", "format": "binary"}},
            "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
        },
    }
}


def get_runner(request: Request) -> DetectionRunner:
    runner: DetectionRunner = request.app.state.runner
    return runner


RunnerDep = Annotated[DetectionRunner, Depends(get_runner)]
router = APIRouter(prefix="/v1", tags=["detector"])


@router.post("/detect", response_model=DetectResponse, responses=_ERRORS, openapi_extra=_DETECT_BODY)
async def detect(request: Request, runner: RunnerDep) -> Response:
    """Detect objects in a stored frame (JSON ``{"frame_key": ...}``) or an uploaded PNG/JPEG."""
    media_type = media_type_of(request)
    body = await request.body()
    if media_type in IMAGE_MEDIA_TYPES:
        return _json(await run_in_threadpool(runner.detect_image, body, media_type))
    if media_type != JSON:
        raise ObjnavError(
            CommonError.UNSUPPORTED_MEDIA_TYPE,
            f"Content-Type must be {JSON}, image/png or image/jpeg, got {media_type or 'none'}",
            accepted=[JSON, "image/png", "image/jpeg"],
        )
    parsed = parse_json_as(DetectRequest, body, "invalid request", unnamed="body")
    return _json(await run_in_threadpool(runner.detect, parsed.frame_key))


def _json(result: DetectResponse | DetectBatchResponse) -> Response:
    """The runner's typed answer serialised once: FastAPI would validate it against the response
    model and serialise it again (the documented schema stays ``response_model``)."""
    return Response(result.model_dump_json(), media_type=JSON)


@router.post(
    "/detect/batch", response_model=DetectBatchResponse, responses=_ERRORS, dependencies=[JsonBody]
)
def detect_batch(body: DetectBatchRequest, runner: RunnerDep) -> Response:
    """Detect in several stored frames; cached frames are answered from Redis, the rest in one batch."""
    return _json(DetectBatchResponse(results=runner.detect_batch(body.frame_keys)))


@router.get("/model", response_model=ModelInfoModel)
def get_model(runner: RunnerDep, request: Request) -> ModelInfoModel:
    """The backend, weights, class mapping, threshold and device in use."""
    return model_info(runner.backend, request.app.state.settings)


def _load(backend: Backend, settings: DetectorSettings) -> None:
    try:
        backend.load()
    except WeightsError as exc:
        log.error(
            "detector: %s. The service stays up and /readyz answers 503 until this is fixed "
            "(set OBJNAV_DETECTOR_WEIGHTS=/path/to/weights.pt or .onnx, train with "
            "`objnav detector train`, or use OBJNAV_DETECTOR_BACKEND=ground-truth), then restart.",
            exc,
        )


def create_app(settings: DetectorSettings) -> FastAPI:
    @contextmanager
    def resources(app: FastAPI) -> Iterator[None]:
        store: Store = app.state.store
        backend = make_backend(settings)
        _load(backend, settings)
        cache = RedisDetectionCache(store, settings.episode_ttl_s)
        app.state.runner = DetectionRunner(
            backend, store, cache, settings.max_image_pixels, settings.max_batch
        )
        yield

    def model_check(app: FastAPI) -> str | None:
        runner: DetectionRunner | None = getattr(app.state, "runner", None)
        return "starting" if runner is None else runner.backend.load_error

    def info(app: FastAPI) -> dict[str, object]:
        runner: DetectionRunner | None = getattr(app.state, "runner", None)
        if runner is None:
            return {}
        return model_info(runner.backend, settings).model_dump(exclude={"classes"})

    return create_service_app(
        settings,
        title="objnav detector",
        description="Object detection on stored frames or uploaded images: YOLO weights from a path, "
        "or the simulator's ground truth.",
        routers=[router],
        readiness_checks={"model": model_check},
        resources=resources,
        info=info,
    )
