"""The edge's guards, enforced before a handler runs: the shared token, the body size limit and
the JSON value budget."""

from __future__ import annotations

import hmac
import json

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from objnav.errors import CommonError, ObjnavError


def _too_large(limit: int, size: int | None) -> ObjnavError:
    said = f"{size} bytes" if size is not None else "more"
    return ObjnavError(
        CommonError.PAYLOAD_TOO_LARGE,
        f"request body of {said} exceeds the limit of {limit} bytes",
        limit_bytes=limit,
    )


async def _send_error(send: Send, error: ObjnavError, extra: list[tuple[bytes, bytes]] | None = None) -> None:
    body = json.dumps(error.to_body()).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": error.status, "headers": headers + (extra or [])})
    await send({"type": "http.response.body", "body": body})


def _too_many_values(limit: int, counted: int) -> ObjnavError:
    return ObjnavError(
        CommonError.PAYLOAD_TOO_LARGE,
        f"JSON body of up to {counted} values exceeds the limit of {limit} "
        "(counted before parsing as its brackets, braces, commas and colons, strings included)",
        limit_values=limit,
    )


def is_json_media_type(media_type: bytes) -> bool:
    """What FastAPI parses as JSON: application/json, application/*+json, and no Content-Type."""
    return media_type in (b"", b"application/json") or (
        media_type.startswith(b"application/") and media_type.endswith(b"+json")
    )


def json_values_bound(body: bytes) -> int:
    """An upper bound on the values (objects, arrays, members, items, keys) ``json.loads(body)``
    would build, read from the raw bytes in C (``bytes.count``), without parsing: every value but
    the first follows a comma or a colon or opens a container. Structural characters inside
    strings count too, so the bound is never below the truth."""
    return 1 + sum(body.count(char) for char in (b"[", b"{", b",", b":"))


class BodyLimitMiddleware:
    """Rejects bodies over ``limit_bytes`` (JSON bodies: over ``json_limit_bytes``, or with more
    than ``json_max_values`` values) with a typed 413.

    A declared ``Content-Length`` is checked up front; a chunked body is buffered up to the limit
    and refused as soon as it passes it. A JSON body is buffered whole (it is at most
    ``json_limit_bytes``) and its values counted before any handler parses it: the parser builds
    Python objects of 35-80 bytes per value, up to 35 times the body's size, so the byte limit
    alone does not bound the memory a JSON body costs.
    """

    def __init__(
        self,
        app: ASGIApp,
        limit_bytes: int,
        json_limit_bytes: int | None = None,
        json_max_values: int | None = None,
    ) -> None:
        self.app = app
        self.any_limit = limit_bytes
        self.json_limit = min(limit_bytes, json_limit_bytes or limit_bytes)
        self.json_max_values = json_max_values

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        media_type = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
        is_json = is_json_media_type(media_type) and scope.get("method") not in BODYLESS_METHODS
        limit = self.json_limit if is_json else self.any_limit
        declared = headers.get(b"content-length")
        if declared is not None:
            try:
                size = int(declared)
            except ValueError:
                await _send_error(send, ObjnavError(CommonError.VALIDATION_ERROR, "bad Content-Length"))
                return
            if size > limit:
                await _send_error(send, _too_large(limit, size))
                return
            if not is_json or self.json_max_values is None:
                await self.app(scope, receive, send)
                return
        elif scope.get("method") in BODYLESS_METHODS:
            await self.app(scope, receive, send)
            return
        body = await _read_limited(receive, limit)
        if body is None:  # the client went away
            return
        if isinstance(body, ObjnavError):
            await _send_error(send, body)
            return
        if is_json and self.json_max_values is not None:
            counted = json_values_bound(body)
            if counted > self.json_max_values:
                await _send_error(send, _too_many_values(self.json_max_values, counted))
                return
        await self.app(scope, _replay(body, receive), send)


BODYLESS_METHODS = frozenset({"GET", "HEAD", "DELETE", "OPTIONS"})


async def _read_limited(receive: Receive, limit: int) -> bytes | ObjnavError | None:
    """The whole body, a 413 as soon as it passes ``limit``, or None if the client disconnected."""
    chunks: list[bytes] = []
    total = 0
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            return None
        chunk = message.get("body", b"")
        total += len(chunk)
        if total > limit:
            return _too_large(limit, None)
        chunks.append(chunk)
        if not message.get("more_body", False):
            return b"".join(chunks)


def _replay(body: bytes, receive: Receive) -> Receive:
    """The body as one message (Starlette then holds this one copy), then the real channel."""
    replayed = False

    async def replay() -> Message:
        nonlocal replayed
        if not replayed:
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay


OPEN_PATHS = frozenset({"/healthz", "/readyz"})
"""What answers without the token: liveness and readiness (process managers, load balancers)."""


class TokenMiddleware:
    """With a token configured, every other request needs ``Authorization: Bearer <token>``
    (compared in constant time); a missing or wrong one is a typed 401 UNAUTHORIZED."""

    def __init__(self, app: ASGIApp, token: str) -> None:
        self.app = app
        self.expected = f"Bearer {token}".encode()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("path") in OPEN_PATHS:
            await self.app(scope, receive, send)
            return
        given = dict(scope.get("headers") or []).get(b"authorization", b"")
        if hmac.compare_digest(given, self.expected):
            await self.app(scope, receive, send)
            return
        error = ObjnavError(
            CommonError.UNAUTHORIZED,
            "this service needs 'Authorization: Bearer <OBJNAV_API_TOKEN>'"
            + (" (the token given is wrong)" if given else ""),
        )
        await _send_error(send, error, [(b"www-authenticate", b"Bearer")])
