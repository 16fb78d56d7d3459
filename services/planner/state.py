"""Where the planner's per-episode stuck state lives, behind one protocol: Redis for the
service (:class:`RedisStates`, a versioned hash at ``keys.episode(id, "planner")``), memory for
the in-process client (:class:`MemoryStates`); and the episode's map as the mapper stored it."""

from __future__ import annotations

import json
import random
import threading
import time
from collections.abc import Callable
from typing import Protocol, TypeVar

from objnav import keys
from objnav.contracts.planner import PLANNER_STATE_FIELD, PLANNER_STATE_PART, PlannerError
from objnav.errors import ConflictError, ObjnavError
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store
from services.planner.core.stuck import EpisodeState

T = TypeVar("T")


class EpisodeStates(Protocol):
    """Where the per-episode stuck state lives: Redis for the service, a dict in process."""

    def load(self, episode_id: str) -> EpisodeState: ...

    def update(self, episode_id: str, change: Callable[[EpisodeState], T]) -> T:
        """Run ``change`` on the current state and store what it made of it, atomically: a
        concurrent update makes ``change`` run again on the newer state (none is lost). A
        failure inside ``change`` stores nothing."""
        ...


class RedisStates:
    """Stuck state in a versioned hash in Redis (TTL: the store's episode TTL), updated by
    compare-and-set like the mapper's map: concurrent plans for one episode lose no update."""

    def __init__(self, store: Store, attempts: int = 64) -> None:
        self.store = store
        self.attempts = attempts

    def _key(self, episode_id: str) -> str:
        return keys.episode(episode_id, PLANNER_STATE_PART)

    @staticmethod
    def _state_of(fields: dict[str, bytes]) -> EpisodeState:
        blob = fields.get(PLANNER_STATE_FIELD)
        if blob is None:
            return EpisodeState()
        try:
            return EpisodeState.from_json(json.loads(blob))
        except (TypeError, ValueError):  # written by an incompatible version: start afresh
            return EpisodeState()

    def load(self, episode_id: str) -> EpisodeState:
        return self._state_of(self.store.get_versioned(self._key(episode_id)).fields)

    def update(self, episode_id: str, change: Callable[[EpisodeState], T]) -> T:
        key = self._key(episode_id)
        for attempt in range(self.attempts):
            current = self.store.get_versioned(key)
            state = self._state_of(current.fields)
            result = change(state)
            blob = json.dumps(state.to_json()).encode()
            try:
                self.store.put_versioned(key, current.version, {PLANNER_STATE_FIELD: blob})
                return result
            except ConflictError:  # another plan of this episode committed first: redo on its state
                time.sleep(random.uniform(0, 0.002 * (attempt + 1)))
        raise ConflictError(f"{key}: gave up after {self.attempts} concurrent updates", key=key)

    def drop(self, episode_id: str) -> None:
        self.store.delete(self._key(episode_id))


class MemoryStates:
    """Stuck state in a dict (the in-process client); one update at a time."""

    def __init__(self) -> None:
        self.states: dict[str, EpisodeState] = {}
        self._lock = threading.Lock()

    def load(self, episode_id: str) -> EpisodeState:
        state = self.states.get(episode_id)
        return state.copy() if state else EpisodeState()

    def update(self, episode_id: str, change: Callable[[EpisodeState], T]) -> T:
        with self._lock:  # in process, one update at a time is the atomicity
            state = self.load(episode_id)
            result = change(state)
            self.states[episode_id] = state.copy()
            return result


def load_map(store: Store, episode_id: str) -> tuple[LayoutMap, int]:
    """The episode's layout map and its version; MAP_NOT_FOUND if the mapper wrote none."""
    versioned = store.get_versioned(keys.episode(episode_id, MAP_PART))
    if versioned.version == 0 or not versioned.fields:
        raise ObjnavError(
            PlannerError.MAP_NOT_FOUND,
            f"no map for episode {episode_id!r} (the mapper writes it at its first observation)",
            episode_id=episode_id,
        )
    try:
        return LayoutMap.from_fields(versioned.fields), versioned.version
    except (KeyError, ValueError, TypeError) as exc:
        raise ObjnavError(
            PlannerError.INVALID_MAP, f"the stored map of {episode_id!r} is unreadable: {exc!r}"
        ) from None
