"""The factory every service's ``create_app(settings)`` builds on.

It gives each app the shared edge: ``GET /healthz`` (alive), ``GET /readyz``
(Redis reachable and the service's own checks pass; 503 with the reasons
otherwise), ``GET /metrics`` (Prometheus text), a body-size limit, the typed
error handlers, and the Redis :class:`~objnav.store.Store` on ``app.state``.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable, Iterable, Sequence
from contextlib import AbstractContextManager, asynccontextmanager, nullcontext
from typing import Any

from fastapi import APIRouter, FastAPI, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel

from objnav import __version__
from objnav.contracts.common import ErrorResponse
from objnav.errors import ObjnavError
from objnav.service.errors import install_error_handlers
from objnav.service.limits import BodyLimitMiddleware, TokenMiddleware
from objnav.service.metrics import CONTENT_TYPE, MetricsMiddleware, RequestMetrics
from objnav.settings import ServiceSettings
from objnav.store import Store, connect

ReadinessCheck = Callable[[FastAPI], str | None]
"""Returns ``None`` when ready, else a reason (e.g. 'weights not found at /x.pt')."""

Resources = Callable[[FastAPI], AbstractContextManager[Any]]
"""Opened when the app starts (load models, open clients), closed when it stops."""


class Health(BaseModel):
    status: str
    service: str
    version: str


class Readiness(BaseModel):
    ready: bool
    service: str
    reasons: list[str]
    checks: dict[str, str]
    info: dict[str, Any] = {}


def _store_check(app: FastAPI) -> str | None:
    store: Store = app.state.store
    try:
        store.ping()
    except ObjnavError as exc:
        return exc.message
    return None


def create_service_app(
    settings: ServiceSettings,
    *,
    title: str,
    description: str,
    routers: Sequence[APIRouter] = (),
    readiness_checks: dict[str, ReadinessCheck] | None = None,
    resources: Resources | None = None,
    info: Callable[[FastAPI], dict[str, Any]] | None = None,
) -> FastAPI:
    """Build a service app. ``info`` adds service facts (renderer, model) to ``/readyz``."""
    service = settings.service.value
    checks: dict[str, ReadinessCheck] = {"redis": _store_check, **(readiness_checks or {})}

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        logging.basicConfig(level=settings.log_level.upper())
        client = connect(settings.redis_url, settings.redis_timeout_s)
        app.state.store = Store(client, settings.episode_ttl_s)
        with resources(app) if resources else nullcontext():
            yield
        client.close()

    app = FastAPI(title=title, description=description, version=__version__, lifespan=lifespan)
    app.state.settings = settings
    metrics = RequestMetrics(service)
    install_error_handlers(app)

    @app.get("/healthz", tags=["ops"], response_model=Health)
    def healthz() -> Health:
        return Health(status="ok", service=service, version=__version__)

    @app.get("/readyz", tags=["ops"], response_model=Readiness, responses={503: {"model": Readiness}})
    async def readyz(request: Request) -> JSONResponse:
        results = await run_in_threadpool(_run_checks, request.app, checks)
        reasons = [f"{name}: {why}" for name, why in results.items() if why is not None]
        body = Readiness(
            ready=not reasons,
            service=service,
            reasons=reasons,
            checks={name: why or "ok" for name, why in results.items()},
            info=info(request.app) if info else {},
        )
        return JSONResponse(body.model_dump(), status_code=200 if body.ready else 503)

    @app.get("/metrics", tags=["ops"], response_class=Response)
    def prometheus() -> Response:
        return Response(metrics.render(), media_type=CONTENT_TYPE)

    for router in routers:  # the 422 puts ErrorResponse among the document's schemas
        app.include_router(router, responses={422: {"model": ErrorResponse}})
    document_error_statuses(app, token=settings.api_token is not None)
    app.add_middleware(
        BodyLimitMiddleware,
        limit_bytes=settings.max_body_bytes,
        json_limit_bytes=settings.max_json_body_bytes,
        json_max_values=settings.max_json_values,
    )
    if settings.api_token is not None:  # outermost but metrics: refused before any body is read
        app.add_middleware(TokenMiddleware, token=settings.api_token.get_secret_value())
    app.add_middleware(MetricsMiddleware, metrics=metrics)
    return app


READ_ERRORS = (404, 422, 503)
"""What any read route may answer besides 200: unknown key or episode, a bad id, Redis down."""
WRITE_ERRORS = (400, 404, 409, 413, 415, 422, 503)
"""And a route with a body: malformed array, conflict, too large, wrong media type."""
_ERROR_REF = {"$ref": "#/components/schemas/ErrorResponse"}


def document_error_statuses(app: FastAPI, token: bool = False) -> None:
    """Every /v1 operation of the OpenAPI document lists the error statuses the shared edge can
    give it (body :class:`~objnav.contracts.common.ErrorResponse`), on top of its own; 401 too
    when the app checks a token."""
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = generate()
        for path, operations in schema.get("paths", {}).items():
            if not path.startswith("/v1"):
                continue
            for method, operation in operations.items():
                statuses = WRITE_ERRORS if method in {"post", "put", "patch"} else READ_ERRORS
                for status in (401, *statuses) if token else statuses:
                    operation.setdefault("responses", {}).setdefault(
                        str(status),
                        {"description": "Error", "content": {"application/json": {"schema": _ERROR_REF}}},
                    )
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def _run_checks(app: FastAPI, checks: dict[str, ReadinessCheck]) -> dict[str, str | None]:
    results: dict[str, str | None] = {}
    for name, check in checks.items():
        try:
            results[name] = check(app)
        except Exception as exc:  # a broken check must say why, not crash readyz
            results[name] = f"check failed: {type(exc).__name__}: {exc}"
    return results


def iter_routes(app: FastAPI) -> Iterable[str]:
    return (getattr(r, "path", "") for r in app.routes)
