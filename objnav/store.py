"""The Redis store: frames, arrays, JSON values and versioned values.

Every Redis failure surfaces as :class:`~objnav.errors.StoreUnavailableError`
(HTTP 503 with the reason). The client reconnects by itself on the next
command, so a service recovers as soon as Redis is back.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
import redis
from redis.backoff import NoBackoff
from redis.retry import Retry

from objnav import keys
from objnav.encoding import ArraySpec, decode_array, encode_array
from objnav.errors import ConflictError, KeyNotFoundError, StoreUnavailableError

META_FIELD = "meta"
VERSION_FIELD = "version"
T = TypeVar("T")

# Compare-and-set of a versioned hash: succeeds only if the stored version is ARGV[1].
_CAS_SCRIPT = """
local current = redis.call('HGET', KEYS[1], 'version')
if (current or '0') ~= ARGV[1] then return -1 end
local new = tonumber(ARGV[1]) + 1
for i = 3, #ARGV, 2 do redis.call('HSET', KEYS[1], ARGV[i], ARGV[i + 1]) end
redis.call('HSET', KEYS[1], 'version', tostring(new))
if tonumber(ARGV[2]) > 0 then redis.call('EXPIRE', KEYS[1], ARGV[2]) end
return new
"""


def connect(url: str, timeout_s: float = 2.0) -> redis.Redis:
    """A client that fails fast (one retry, no backoff) instead of hanging."""
    return redis.Redis.from_url(
        url,
        socket_timeout=timeout_s,
        socket_connect_timeout=timeout_s,
        retry=Retry(NoBackoff(), 1),
        health_check_interval=10,
    )


@contextmanager
def redis_errors() -> Iterator[None]:
    """Any Redis failure inside the block becomes a typed StoreUnavailableError (503)."""
    try:
        yield
    except (redis.ConnectionError, redis.TimeoutError) as exc:
        raise StoreUnavailableError(str(exc) or type(exc).__name__) from None
    except redis.ResponseError as exc:
        raise StoreUnavailableError(f"Redis refused the command: {exc}") from None


def _as_bytes(value: object) -> bytes:
    # The client never decodes responses (decode_responses=False), so values are bytes.
    if not isinstance(value, bytes):
        raise StoreUnavailableError(f"unexpected Redis value type {type(value).__name__}")
    return value


@dataclass(frozen=True)
class Versioned:
    """A versioned hash: ``version`` 0 means the key does not exist yet."""

    version: int
    fields: dict[str, bytes]


class Store:
    """Typed access to the shared state. ``ttl_s`` applies to frame and episode keys."""

    def __init__(self, client: redis.Redis, ttl_s: int) -> None:
        self.redis = client
        self.ttl_s = ttl_s
        self._cas = client.register_script(_CAS_SCRIPT)

    # -- health ---------------------------------------------------------------
    def ping(self) -> None:
        with redis_errors():
            self.redis.ping()

    # -- frames ---------------------------------------------------------------
    def put_frame(
        self,
        frame_id: str,
        arrays: Mapping[str, npt.NDArray[np.generic]],
        meta: Mapping[str, Any] | None = None,
    ) -> str:
        """Store one observation's channels under one key; returns the frame key."""
        key = keys.frame(frame_id)
        mapping: dict[str, bytes] = {name: encode_array(arr) for name, arr in arrays.items()}
        mapping[META_FIELD] = json.dumps(dict(meta or {})).encode()
        with redis_errors():
            pipe = self.redis.pipeline(transaction=True)
            pipe.delete(key)
            pipe.hset(key, mapping=mapping)  # type: ignore[arg-type]
            pipe.expire(key, self.ttl_s)
            pipe.execute()
        return key

    def get_frame(
        self,
        frame_key: str,
        channels: Sequence[str],
        specs: Mapping[str, ArraySpec] | None = None,
    ) -> dict[str, npt.NDArray[np.generic]]:
        """Read the given channels of a frame; a missing frame or channel is a 404."""
        key = keys.frame(keys.frame_id_of(frame_key))
        with redis_errors():
            values = self.redis.hmget(key, list(channels))
        out: dict[str, npt.NDArray[np.generic]] = {}
        for name, blob in zip(channels, values, strict=True):
            if blob is None:
                if not self.exists(key):
                    raise KeyNotFoundError(frame_key, "frame")
                raise KeyNotFoundError(f"{frame_key}#{name}", "frame channel")
            spec = (specs or {}).get(name)
            out[name] = decode_array(_as_bytes(blob), spec, name=name)
        return out

    def get_frame_fields(self, frame_key: str) -> dict[str, bytes]:
        """All raw fields of a frame (encoded channels and ``meta``); empty if absent."""
        key = keys.frame(keys.frame_id_of(frame_key))
        with redis_errors():
            raw: dict[bytes, bytes] = self.redis.hgetall(key)  # type: ignore[assignment]
        return {k.decode(): v for k, v in raw.items()}

    def put_frame_channel(self, frame_key: str, channel: str, array: npt.NDArray[np.generic]) -> None:
        """Add one channel to a frame, creating the frame if needed. Channels are write-once:
        one that exists already is a 409 (nobody rewrites what a frame source recorded)."""
        self.put_frame_channel_encoded(frame_key, channel, encode_array(array))

    def put_frame_channel_encoded(self, frame_key: str, channel: str, blob: bytes) -> None:
        """:meth:`put_frame_channel` of an array already encoded (and checked by the caller)."""
        key = keys.frame(keys.frame_id_of(frame_key))
        with redis_errors():
            pipe = self.redis.pipeline(transaction=True)
            pipe.hsetnx(key, channel, blob)
            pipe.hsetnx(key, META_FIELD, b"{}")
            pipe.expire(key, self.ttl_s)
            added, *_ = pipe.execute()
        if not added:
            raise ConflictError(f"frame {frame_key!r} already has a {channel!r} channel", channel=channel)

    def get_frame_meta(self, frame_key: str) -> dict[str, Any]:
        key = keys.frame(keys.frame_id_of(frame_key))
        with redis_errors():
            blob = self.redis.hget(key, META_FIELD)
        if blob is None:
            raise KeyNotFoundError(frame_key, "frame")
        meta: dict[str, Any] = json.loads(blob)
        return meta

    # -- plain values ---------------------------------------------------------
    def exists(self, key: str) -> bool:
        with redis_errors():
            return bool(self.redis.exists(key))

    def put_array(self, key: str, array: npt.NDArray[np.generic], ttl_s: int | None = None) -> None:
        with redis_errors():
            self.redis.set(key, encode_array(array), ex=ttl_s if ttl_s is not None else self.ttl_s)

    def get_array(self, key: str, spec: ArraySpec | None = None) -> npt.NDArray[np.generic]:
        with redis_errors():
            blob = self.redis.get(key)
        if blob is None:
            raise KeyNotFoundError(key)
        return decode_array(_as_bytes(blob), spec, name=key)

    def put_json(self, key: str, value: Any, ttl_s: int | None = None) -> None:
        """Store JSON; ``ttl_s=0`` stores without expiry (run records)."""
        ttl = self.ttl_s if ttl_s is None else ttl_s
        with redis_errors():
            self.redis.set(key, json.dumps(value), ex=ttl or None)

    def get_json(self, key: str) -> Any:
        with redis_errors():
            blob = self.redis.get(key)
        if blob is None:
            raise KeyNotFoundError(key)
        return json.loads(blob)

    def keys_matching(self, pattern: str, limit: int) -> list[str]:
        """Up to ``limit`` keys matching a glob ``pattern`` (SCAN: never blocks Redis)."""
        found: list[str] = []
        with redis_errors():
            for key in self.redis.scan_iter(match=pattern, count=500):
                found.append(_as_bytes(key).decode())
                if len(found) >= limit:
                    break
        return found

    def delete(self, *keys_: str) -> None:
        with redis_errors():
            if keys_:
                self.redis.delete(*keys_)

    # -- versioned values -------------------------------------------------------
    def get_versioned(self, key: str) -> Versioned:
        with redis_errors():
            raw: dict[bytes, bytes] = self.redis.hgetall(key)  # type: ignore[assignment]
        fields = {k.decode(): v for k, v in raw.items()}
        version = int(fields.pop(VERSION_FIELD, b"0"))
        return Versioned(version, fields)

    def put_versioned(
        self, key: str, expected_version: int, fields: Mapping[str, bytes], ttl_s: int | None = None
    ) -> int:
        """Write ``fields`` if the stored version is still ``expected_version``; return the new one."""
        ttl = self.ttl_s if ttl_s is None else ttl_s
        args: list[Any] = [str(expected_version), str(ttl)]
        for name, value in fields.items():
            args += [name, value]
        with redis_errors():
            new_version = int(self._cas(keys=[key], args=args))
        if new_version < 0:
            raise ConflictError(f"{key} changed concurrently", key=key, expected=expected_version)
        return new_version

    def update_versioned(
        self,
        key: str,
        update: Callable[[Versioned], Mapping[str, bytes]],
        attempts: int = 8,
    ) -> int:
        """Read-modify-write with optimistic concurrency: ``update`` may run more than once.

        A failure inside ``update`` leaves the stored value untouched.
        """
        for _ in range(attempts):
            current = self.get_versioned(key)
            try:
                return self.put_versioned(key, current.version, update(current))
            except ConflictError:
                continue
        raise ConflictError(f"{key}: gave up after {attempts} concurrent updates", key=key)
