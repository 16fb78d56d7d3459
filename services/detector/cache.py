"""Where detections are cached: Redis for the service, a dict for the in-process client.

Entries are keyed by :func:`objnav.keys.cache` ``("detections", cache_id, frame_key)``,
where ``cache_id`` names the backend, the weights digest and every setting that
changes the output, and ``frame_key`` is the canonical ``objnav:frame:<id>``.
"""

from __future__ import annotations

import threading
from typing import Protocol

from objnav import keys
from objnav.contracts.detector import DetectResponse
from objnav.errors import KeyNotFoundError
from objnav.store import Store

CACHE_KIND = "detections"


def detections_key(cache_id: str, frame_key: str) -> str:
    return keys.cache(CACHE_KIND, cache_id, frame_key)


class DetectionCache(Protocol):
    def get(self, key: str) -> DetectResponse | None: ...

    def put(self, key: str, response: DetectResponse) -> None: ...


class RedisDetectionCache:
    """Cached responses as JSON in Redis, expiring with the episode TTL."""

    def __init__(self, store: Store, ttl_s: int) -> None:
        self.store = store
        self.ttl_s = ttl_s

    def get(self, key: str) -> DetectResponse | None:
        try:
            return DetectResponse.model_validate(self.store.get_json(key))
        except KeyNotFoundError:
            return None

    def put(self, key: str, response: DetectResponse) -> None:
        self.store.put_json(key, response.model_dump(mode="json"), ttl_s=self.ttl_s)


class MemoryDetectionCache:
    """A dict, for the in-process client (no Redis); unbounded, lives as long as the client."""

    def __init__(self) -> None:
        self._entries: dict[str, DetectResponse] = {}
        self._lock = threading.Lock()

    def get(self, key: str) -> DetectResponse | None:
        with self._lock:
            return self._entries.get(key)

    def put(self, key: str, response: DetectResponse) -> None:
        with self._lock:
            self._entries[key] = response

    def __len__(self) -> int:
        return len(self._entries)
