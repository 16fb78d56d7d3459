"""Score caches: by (model, mode, context sentence, labels). Redis for the service, a dict in-process."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Protocol

from objnav import keys
from objnav.errors import KeyNotFoundError, StoreUnavailableError
from objnav.store import Store

log = logging.getLogger("objnav.scorer.cache")

LABEL_SEPARATOR = "\x1e"


def score_key(model: str, mode: str, context: str, labels: Sequence[str]) -> str:
    """``objnav:cache:score:{digest}`` of what determines a distribution."""
    return keys.cache("score", model, mode, context, LABEL_SEPARATOR.join(labels))


class ScoreCache(Protocol):
    def get(self, key: str) -> list[float] | None: ...

    def put(self, key: str, probabilities: list[float]) -> None: ...


class MemoryScoreCache:
    """In-process cache (the local client), bounded: the oldest entries go first."""

    def __init__(self, max_entries: int = 10_000) -> None:
        self.max_entries = max_entries
        self._items: dict[str, list[float]] = {}

    def get(self, key: str) -> list[float] | None:
        return self._items.get(key)

    def put(self, key: str, probabilities: list[float]) -> None:
        if len(self._items) >= self.max_entries:
            self._items.pop(next(iter(self._items)))
        self._items[key] = list(probabilities)


class RedisScoreCache:
    """Shared by every replica: a JSON list of probabilities per key, with a time-to-live.

    A cache that cannot be reached is a miss, not a failure: scoring goes on without it
    (``/readyz`` still reports Redis as down).
    """

    def __init__(self, store: Store, ttl_s: int) -> None:
        self.store = store
        self.ttl_s = ttl_s

    def get(self, key: str) -> list[float] | None:
        try:
            value = self.store.get_json(key)
        except KeyNotFoundError:
            return None
        except StoreUnavailableError as exc:
            log.warning("score cache unavailable: %s", exc.message)
            return None
        return [float(v) for v in value] if isinstance(value, list) else None

    def put(self, key: str, probabilities: list[float]) -> None:
        try:
            self.store.put_json(key, list(probabilities), ttl_s=self.ttl_s)
        except StoreUnavailableError as exc:
            log.warning("score not cached: %s", exc.message)
