"""Retries with backoff over a time window around service calls, and per-service timings.

A call failing with a transient error (a service or Redis unavailable, a timeout, the sim's
episode lock still held) is retried with exponential backoff (``first_backoff_s`` doubling up
to ``max_backoff_s``) until ``window_s`` has passed since its first attempt: long enough, by
default, for ``objnav up`` to restart a killed service (about 10 s) or for Redis to come back.
A call still failing then raises :class:`ServiceFailureError` naming the service, the last
error, the attempts and the time spent: the episode is recorded as failed-with-reason, never as
a navigation failure, and the run goes on.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from statistics import median
from typing import TypeVar

from objnav.contracts.sim import SimError
from objnav.errors import CommonError, ObjnavError

T = TypeVar("T")
TRANSIENT = frozenset(
    {
        CommonError.UPSTREAM_UNAVAILABLE,
        CommonError.STORE_UNAVAILABLE,
        CommonError.NOT_READY,
        SimError.EPISODE_BUSY,  # the lock of a request that died expires by itself
    }
)
DEFAULT_RETRY_WINDOW_S = 60.0
DEFAULT_FIRST_BACKOFF_S = 0.25
DEFAULT_MAX_BACKOFF_S = 4.0


class ServiceFailureError(Exception):
    """A service kept failing: the episode cannot be judged."""


@dataclass
class Caller:
    window_s: float = DEFAULT_RETRY_WINDOW_S
    first_backoff_s: float = DEFAULT_FIRST_BACKOFF_S
    max_backoff_s: float = DEFAULT_MAX_BACKOFF_S
    sleep: Callable[[float], None] = time.sleep
    clock: Callable[[], float] = time.monotonic
    timings_ms: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    """Calls of one step may run on two threads (the episode's pipeline)."""

    def __call__(self, service: str, fn: Callable[..., T], *args: object) -> T:
        first = self.clock()
        backoff_s = self.first_backoff_s
        attempt = 0
        while True:
            attempt += 1
            start = time.perf_counter()
            try:
                result = fn(*args)
            except ObjnavError as exc:
                if exc.code not in TRANSIENT and exc.status < 500:
                    raise
                spent_s = self.clock() - first
                if spent_s + backoff_s > self.window_s:
                    raise ServiceFailureError(
                        f"{service}: {exc.code}: {exc.message} (still failing after {attempt} attempts "
                        f"over {spent_s:.1f} s; retry window {self.window_s:g} s)"
                    ) from exc
                self.sleep(backoff_s)
                backoff_s = min(2 * backoff_s, self.max_backoff_s)
                continue
            with self._lock:
                self.timings_ms[service].append((time.perf_counter() - start) * 1000.0)
            return result

    def medians_ms(self) -> dict[str, float]:
        with self._lock:
            return {name: round(median(values), 3) for name, values in self.timings_ms.items() if values}
