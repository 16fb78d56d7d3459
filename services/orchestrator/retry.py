"""Bounded retries with backoff around service calls, and per-service timings.

A call that still fails with a transient error (a service or Redis unavailable, a
timeout) after the retries raises :class:`ServiceFailureError`: the episode is then recorded
as failed-with-reason, never as a navigation failure, and the run goes on.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from statistics import median
from typing import TypeVar

from objnav.errors import CommonError, ObjnavError

T = TypeVar("T")
TRANSIENT = frozenset(
    {CommonError.UPSTREAM_UNAVAILABLE, CommonError.STORE_UNAVAILABLE, CommonError.NOT_READY}
)


class ServiceFailureError(Exception):
    """A service kept failing: the episode cannot be judged."""


@dataclass
class Caller:
    backoff_s: Sequence[float] = (0.5, 1.0, 2.0)
    sleep: Callable[[float], None] = time.sleep
    timings_ms: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    """Calls of one step may run on two threads (the episode's pipeline)."""

    def __call__(self, service: str, fn: Callable[..., T], *args: object) -> T:
        attempts = len(self.backoff_s) + 1
        for attempt in range(attempts):
            start = time.perf_counter()
            try:
                result = fn(*args)
            except ObjnavError as exc:
                if exc.code not in TRANSIENT and exc.status < 500:
                    raise
                if attempt == attempts - 1:
                    raise ServiceFailureError(f"{service}: {exc.code}: {exc.message}") from exc
                self.sleep(self.backoff_s[attempt])
                continue
            with self._lock:
                self.timings_ms[service].append((time.perf_counter() - start) * 1000.0)
            return result
        raise AssertionError("unreachable")

    def medians_ms(self) -> dict[str, float]:
        with self._lock:
            return {name: round(median(values), 3) for name, values in self.timings_ms.items() if values}
