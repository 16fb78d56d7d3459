"""Typed failures shared by every service.

Cores raise :class:`ObjnavError` subclasses carrying an error code; one handler
per app (see :mod:`objnav.service.app`) maps them to a JSON body
``{"error": {"code", "message", "details"}}`` with the code's HTTP status.
Each service adds its own codes by defining a ``StrEnum`` whose values are
registered with :func:`register_codes`.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


class CommonError(StrEnum):
    """Codes any service can answer with."""

    VALIDATION_ERROR = "VALIDATION_ERROR"
    UNAUTHORIZED = "UNAUTHORIZED"
    NOT_FOUND = "NOT_FOUND"
    METHOD_NOT_ALLOWED = "METHOD_NOT_ALLOWED"
    UNSUPPORTED_MEDIA_TYPE = "UNSUPPORTED_MEDIA_TYPE"
    PAYLOAD_TOO_LARGE = "PAYLOAD_TOO_LARGE"
    MALFORMED_ARRAY = "MALFORMED_ARRAY"
    ARRAY_SPEC_MISMATCH = "ARRAY_SPEC_MISMATCH"
    KEY_NOT_FOUND = "KEY_NOT_FOUND"
    CONFLICT = "CONFLICT"
    STORE_UNAVAILABLE = "STORE_UNAVAILABLE"
    UPSTREAM_UNAVAILABLE = "UPSTREAM_UNAVAILABLE"
    NOT_READY = "NOT_READY"
    INTERNAL = "INTERNAL"


_STATUS: dict[str, int] = {
    CommonError.VALIDATION_ERROR: 422,
    CommonError.UNAUTHORIZED: 401,
    CommonError.NOT_FOUND: 404,
    CommonError.METHOD_NOT_ALLOWED: 405,
    CommonError.UNSUPPORTED_MEDIA_TYPE: 415,
    CommonError.PAYLOAD_TOO_LARGE: 413,
    CommonError.MALFORMED_ARRAY: 400,
    CommonError.ARRAY_SPEC_MISMATCH: 422,
    CommonError.KEY_NOT_FOUND: 404,
    CommonError.CONFLICT: 409,
    CommonError.STORE_UNAVAILABLE: 503,
    CommonError.UPSTREAM_UNAVAILABLE: 503,
    CommonError.NOT_READY: 503,
    CommonError.INTERNAL: 500,
}


def register_codes(statuses: dict[StrEnum, int]) -> None:
    """Give a service's own error codes their HTTP status (4xx for bad input)."""
    for code, status in statuses.items():
        existing = _STATUS.get(str(code))
        if existing is not None and existing != status:
            raise ValueError(f"error code {code} already registered with status {existing}")
        _STATUS[str(code)] = status


def status_of(code: str) -> int:
    return _STATUS.get(code, 400)


class ObjnavError(Exception):
    """A failure with a typed code, a human message and optional details."""

    def __init__(self, code: StrEnum | str, message: str, **details: Any) -> None:
        super().__init__(message)
        self.code = str(code)
        self.message = message
        self.details = details

    @property
    def status(self) -> int:
        return status_of(self.code)

    def to_body(self) -> dict[str, Any]:
        return {"error": {"code": self.code, "message": self.message, "details": self.details}}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.code}: {self.message})"


class MalformedArrayError(ObjnavError):
    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(CommonError.MALFORMED_ARRAY, message, **details)


class ArraySpecMismatchError(ObjnavError):
    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(CommonError.ARRAY_SPEC_MISMATCH, message, **details)


class KeyNotFoundError(ObjnavError):
    def __init__(self, key: str, what: str = "key") -> None:
        super().__init__(
            CommonError.KEY_NOT_FOUND, f"{what} {key!r} not found (unknown or expired)", key=key
        )


class StoreUnavailableError(ObjnavError):
    def __init__(self, reason: str) -> None:
        super().__init__(CommonError.STORE_UNAVAILABLE, f"Redis unavailable: {reason}")


class ConflictError(ObjnavError):
    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(CommonError.CONFLICT, message, **details)


class UpstreamUnavailableError(ObjnavError):
    def __init__(self, service: str, reason: str) -> None:
        super().__init__(
            CommonError.UPSTREAM_UNAVAILABLE, f"{service} unavailable: {reason}", service=service
        )


def validation_details(exc: Any) -> list[dict[str, Any]]:
    """``[{"loc": [...], "msg": ..., "type": ...}]`` of a pydantic (or FastAPI request)
    ``ValidationError``: the ``errors`` detail of a VALIDATION_ERROR."""
    return [
        {"loc": [str(p) for p in err.get("loc", ())], "msg": str(err.get("msg", "")), "type": err.get("type")}
        for err in exc.errors()
    ]


def first_validation_problem(exc: Any, unnamed: str | None = "value") -> str:
    """``'<field>: <message>'`` of a ``ValidationError``'s first error (what a command line, a
    file reader or a service answers instead of a traceback); ``unnamed`` names an error of the
    whole value (``None``: the message alone). The one place such errors are formatted."""
    details = validation_details(exc)
    first = details[0] if details else {"loc": [], "msg": "invalid"}
    field = ".".join(first["loc"]) or unnamed
    return f"{field}: {first['msg']}" if field else str(first["msg"])


def parse_json_as(model: type[M], raw: bytes | str, what: str, unnamed: str) -> M:
    """``model`` from JSON ``raw``; a VALIDATION_ERROR ``'<what>: <field>: <message>'`` if it is
    not one (``unnamed`` names a problem of the whole value). For bodies a route reads itself."""
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        problem = first_validation_problem(exc, unnamed)
        raise ObjnavError(CommonError.VALIDATION_ERROR, f"{what}: {problem}") from None


class InvalidValueError(ObjnavError):
    """A value outside its contract (a pydantic ``ValidationError`` at a command line)."""

    def __init__(self, exc: Any) -> None:
        super().__init__(CommonError.VALIDATION_ERROR, first_validation_problem(exc))
