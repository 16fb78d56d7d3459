"""The edge's guards, enforced before a handler runs: the shared token and the body size limit."""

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


JSON_MEDIA_TYPE = b"application/json"


class BodyLimitMiddleware:
    """Rejects bodies over ``limit_bytes`` (JSON bodies: over ``json_limit_bytes``) with a typed 413.

    A declared ``Content-Length`` is checked up front; a chunked body is buffered
    up to the limit and refused as soon as it passes it.
    """

    def __init__(self, app: ASGIApp, limit_bytes: int, json_limit_bytes: int | None = None) -> None:
        self.app = app
        self.any_limit = limit_bytes
        self.json_limit = min(limit_bytes, json_limit_bytes or limit_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        media_type = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
        limit = self.json_limit if media_type == JSON_MEDIA_TYPE else self.any_limit
        await self._limited(scope, receive, send, headers, limit)

    async def _limited(
        self, scope: Scope, receive: Receive, send: Send, headers: dict[bytes, bytes], limit: int
    ) -> None:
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
            await self.app(scope, receive, send)
            return
        if scope.get("method") in {"GET", "HEAD", "DELETE", "OPTIONS"}:
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        total = 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            total += len(chunk)
            if total > limit:
                await _send_error(send, _too_large(limit, None))
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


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
