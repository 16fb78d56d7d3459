"""The one exception-to-response mapping every app installs."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from objnav.errors import CommonError, ObjnavError, first_validation_problem, validation_details

log = logging.getLogger("objnav.http")

_HTTP_CODES: dict[int, CommonError] = {
    404: CommonError.NOT_FOUND,
    405: CommonError.METHOD_NOT_ALLOWED,
    413: CommonError.PAYLOAD_TOO_LARGE,
    415: CommonError.UNSUPPORTED_MEDIA_TYPE,
    422: CommonError.VALIDATION_ERROR,
    503: CommonError.NOT_READY,
}


def error_response(error: ObjnavError) -> JSONResponse:
    return JSONResponse(error.to_body(), status_code=error.status)


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ObjnavError)
    async def _objnav(_: Request, exc: ObjnavError) -> JSONResponse:
        if exc.status >= 500:
            log.warning("%s: %s", exc.code, exc.message)
        return error_response(exc)

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        details = validation_details(exc)
        message = f"invalid request: {first_validation_problem(exc, None)}" if details else "invalid request"
        return error_response(ObjnavError(CommonError.VALIDATION_ERROR, message, errors=details))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _HTTP_CODES.get(exc.status_code, CommonError.VALIDATION_ERROR)
        if exc.status_code == 404 and exc.detail == "Not Found":
            message = f"no route {request.method} {request.url.path}"
        else:
            message = str(exc.detail)
        body = ObjnavError(code, message).to_body()
        return JSONResponse(body, status_code=exc.status_code, headers=getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _unexpected(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error")
        return error_response(ObjnavError(CommonError.INTERNAL, f"internal error: {type(exc).__name__}"))
