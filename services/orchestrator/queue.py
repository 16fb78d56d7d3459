"""Distributed, resumable evaluation over a Redis Stream with a consumer group.

- ``objnav:run:{run_id}:jobs``: the stream of episode jobs (JSON specs), group ``workers``.
- ``objnav:run:{run_id}:results``: hash episode key -> result JSON, written once (``HSETNX``)
  when an episode ends, so a job redone after a worker died is never counted twice.
- ``objnav:run:{run_id}:config``: the run's configuration (JSON).

A worker reads new entries with ``XREADGROUP`` and, when there are none, claims entries
that another consumer has held for longer than ``claim_idle_ms`` (``XAUTOCLAIM``): a
worker killed with SIGKILL loses only the episode it was running, which another redoes: at once
when the dead worker ran on the same machine (its consumer name holds its host and pid), else after
``claim_idle_ms``. Run keys never expire.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import redis

from objnav import keys
from objnav.store import Store

GROUP = "workers"
FIELD = b"job"


@dataclass(frozen=True)
class Job:
    entry_id: str
    episode_key: str
    spec: dict[str, Any]


def active_runs(client: redis.Redis) -> list[str]:
    return sorted(m.decode() for m in client.smembers(keys.ACTIVE_RUNS))  # type: ignore[union-attr]


class RunQueue:
    def __init__(self, store: Store, run_id: str) -> None:
        self.store = store
        self.redis: redis.Redis = store.redis
        self.run_id = run_id
        self.jobs_key = keys.run(run_id, "jobs")
        self.results_key = keys.run(run_id, "results")
        self.config_key = keys.run(run_id, "config")

    # -- producer -------------------------------------------------------------
    def enqueue(self, specs: Iterable[dict[str, Any]], config: dict[str, Any]) -> int:
        """Add the episodes that have no result yet; return how many were queued. The config is
        written last: a run with a config is queued in full (:meth:`is_queued`; workers started
        before their run wait for it)."""
        try:
            self.redis.xgroup_create(self.jobs_key, GROUP, id="0", mkstream=True)
        except redis.ResponseError as exc:
            if "BUSYGROUP" not in str(exc):
                raise
        self.redis.sadd(keys.ACTIVE_RUNS, self.run_id)
        done = self.finished_keys()
        queued = self._queued_keys()
        count = 0
        for spec in specs:
            key = str(spec["episode_key"])
            if key in done or key in queued:
                continue
            self.redis.xadd(self.jobs_key, {FIELD: json.dumps(spec)})
            count += 1
        self.redis.set(self.config_key, json.dumps(config))
        return count

    def is_queued(self) -> bool:
        """Whether the run has been queued in full (its config exists)."""
        return self.store.exists(self.config_key)

    def restore(self, results: Iterable[dict[str, Any]]) -> int:
        """Record results finished elsewhere (a lost Redis's run, from its results.jsonl); an
        episode already recorded here keeps its result. Returns how many were new."""
        pipe = self.redis.pipeline()
        for result in results:
            pipe.hsetnx(self.results_key, str(result["episode_key"]), json.dumps(result))
        return sum(bool(added) for added in pipe.execute())

    def _queued_keys(self) -> set[str]:
        """Episodes still waiting or in progress: finished entries are deleted from the stream."""
        rows: Any = self.redis.xrange(self.jobs_key)  # redis-py types replies loosely: bytes here
        return {str(json.loads(fields[FIELD])["episode_key"]) for _, fields in rows if fields}

    # -- consumer -------------------------------------------------------------
    def take(
        self, consumer: str, block_ms: int, claim_idle_ms: int, is_gone: Callable[[str], bool] | None = None
    ) -> Job | None:
        """The next job: first one held by a consumer ``is_gone`` says is dead (a worker known to
        have exited: its episode is redone at once), then one held longer than ``claim_idle_ms``
        by anyone, then a new one (waiting up to ``block_ms``)."""
        entries: Any = self._claim_from_gone(consumer, is_gone) if is_gone else []
        if not entries:
            claimed: Any = self.redis.xautoclaim(
                self.jobs_key, GROUP, consumer, min_idle_time=claim_idle_ms, start_id="0-0", count=1
            )
            entries = claimed[1] if claimed else []
        if not entries:
            got: Any = self.redis.xreadgroup(GROUP, consumer, {self.jobs_key: ">"}, count=1, block=block_ms)
            entries = got[0][1] if got else []
        for entry_id, fields in entries:
            if fields is None:  # deleted entry
                continue
            spec = json.loads(fields[FIELD])
            return Job(entry_id.decode(), str(spec["episode_key"]), spec)
        return None

    def _claim_from_gone(self, consumer: str, is_gone: Callable[[str], bool]) -> list[Any]:
        for info in self.redis.xinfo_consumers(self.jobs_key, GROUP):
            name = info["name"].decode() if isinstance(info["name"], bytes) else str(info["name"])
            if name == consumer or not is_gone(name):
                continue
            if not info["pending"]:
                self.redis.xgroup_delconsumer(self.jobs_key, GROUP, name)
                continue
            for pending in self.redis.xpending_range(self.jobs_key, GROUP, "-", "+", 1, consumername=name):
                # min_idle_time: of two workers claiming the same entry, the second gets nothing
                # (unless both saw it idle 0 ms: then both run it, and its result counts once)
                idle_ms = int(pending["time_since_delivered"])
                claimed = self.redis.xclaim(
                    self.jobs_key, GROUP, consumer, min_idle_time=idle_ms, message_ids=[pending["message_id"]]
                )
                if claimed:
                    return list(claimed)
        return []

    def finish(self, job: Job, result: dict[str, Any]) -> bool:
        """Record the result once, then acknowledge and delete the entry; False if already recorded."""
        first = bool(self.redis.hsetnx(self.results_key, job.episode_key, json.dumps(result)))
        pipe = self.redis.pipeline()
        pipe.xack(self.jobs_key, GROUP, job.entry_id)
        pipe.xdel(self.jobs_key, job.entry_id)
        pipe.execute()
        return first

    def heartbeat(self, job: Job, consumer: str) -> None:
        """Reset the entry's idle time so a long episode is not claimed by another worker."""
        self.redis.xclaim(self.jobs_key, GROUP, consumer, min_idle_time=0, message_ids=[job.entry_id])

    # -- progress -------------------------------------------------------------
    def finished_keys(self) -> set[str]:
        keys: Any = self.redis.hkeys(self.results_key)
        return {k.decode() for k in keys}

    def results(self) -> list[dict[str, Any]]:
        return [json.loads(v) for v in self.redis.hvals(self.results_key)]

    def finished_count(self) -> int:
        """How many episodes have a result (one ``HLEN``: cheap to poll)."""
        return int(self.redis.hlen(self.results_key))

    def remaining(self) -> int:
        return int(self.redis.xlen(self.jobs_key))

    def retire_if_done(self) -> bool:
        """Drop the run from the active set once nothing is queued or in progress."""
        if self.remaining() == 0:
            self.redis.srem(keys.ACTIVE_RUNS, self.run_id)
            return True
        return False

    def wait_done(self, total: int, poll_s: float = 1.0, timeout_s: float | None = None) -> bool:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while len(self.finished_keys()) < total:
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(poll_s)
        return True
