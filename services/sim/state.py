"""Where the simulator's episodes live, behind one protocol, and their create/act written once.

:class:`RedisEpisodes` (the service): the state in ``objnav:episode:{id}:sim``, a versioned
hash with the JSON fields ``state`` and ``last`` (the last action's answer), so any replica
serves any episode and a failed request changes nothing: the new state is written last, by
compare-and-set, after the frame is stored, all under a short per-episode lock
(``objnav:episode:{id}:sim-lock``) so concurrent requests cannot mix one's frame with the
other's state. :class:`MemoryEpisodes` (the in-process client): the same in a dict, frames in
the given store or, without one, the last few in memory.

:func:`create_episode` and :func:`act` are what both the app's routes and the in-process
client call.
"""

from __future__ import annotations

import json
import threading
import uuid
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, suppress
from dataclasses import dataclass
from typing import Any, Protocol

import redis

from objnav import keys
from objnav.contracts.common import Action
from objnav.contracts.sim import CreateEpisodeRequest, EpisodeStep, SimError
from objnav.errors import ConflictError, KeyNotFoundError, ObjnavError, StoreUnavailableError
from objnav.store import Store
from services.sim.core.episode import EpisodeState
from services.sim.core.render import Observation
from services.sim.world import World, agent_state_of, frame_id, step_mismatch

STATE_PART = "sim"
STATE_FIELD = "state"
LAST_FIELD = "last"
"""The last action and whether it collided: a replay of it (same step id) answers the same."""
LOCK_PART = "sim-lock"
LOCK_MARGIN_S = 5.0
MAX_MEMORY_FRAMES = 32
"""Frames kept without a store (about 3.7 MB each at 640x480)."""


@dataclass(frozen=True)
class LastAction:
    action: Action
    collided: bool


@dataclass(frozen=True)
class StoredEpisode:
    state: EpisodeState
    version: int
    """Compare-and-set version of the stored state (0: never stored)."""
    last: LastAction | None


class Episodes(Protocol):
    """The simulator's episode state and frames: Redis for the service, memory in process."""

    def exists(self, episode_id: str) -> bool: ...

    def load(self, episode_id: str) -> StoredEpisode:
        """The stored episode; UNKNOWN_EPISODE if there is none."""
        ...

    def lock(self, episode_id: str) -> AbstractContextManager[None]:
        """One writer per episode: a second one meanwhile is EPISODE_BUSY."""
        ...

    def save(self, state: EpisodeState, expected_version: int, last: LastAction | None) -> None:
        """The state and the last action's answer, by compare-and-set on ``expected_version``."""
        ...

    def put_frame(self, state: EpisodeState, obs: Observation, meta: dict[str, Any]) -> str:
        """Store the step's frame; returns its key."""
        ...


def unknown_episode(episode_id: str) -> ObjnavError:
    return ObjnavError(
        SimError.UNKNOWN_EPISODE,
        f"episode {episode_id!r} not found (unknown or expired)",
        episode_id=episode_id,
    )


def _busy(episode_id: str) -> ObjnavError:
    return ObjnavError(
        SimError.EPISODE_BUSY,
        f"episode {episode_id!r} is busy with another request; retry (the lock expires by itself)",
        episode_id=episode_id,
    )


def _exists(episode_id: str) -> ObjnavError:
    return ObjnavError(SimError.EPISODE_EXISTS, f"episode {episode_id!r} exists", episode_id=episode_id)


# -- the operations, over either store -----------------------------------------------------
def create_episode(world: World, episodes: Episodes, request: CreateEpisodeRequest) -> EpisodeStep:
    """Start an episode at ``start_scene`` if given (checked: on the navigable floor, the goal
    reachable), else at the deterministic start of (scene, goal, episode_index); renders step 0.
    A refused request stores nothing."""
    episode_id = keys.check_id(request.episode_id or f"ep-{uuid.uuid4().hex[:16]}", "episode id")
    if episodes.exists(episode_id):
        raise _exists(episode_id)
    start = agent_state_of(request.start_scene)
    state = world.new_episode(episode_id, request.scene, request.goal, request.episode_index, start=start)
    with episodes.lock(episode_id):
        if episodes.exists(episode_id):
            raise _exists(episode_id)
        frame_key = _store_frame(world, episodes, state)
        episodes.save(state, 0, None)
    return world.step_response(state, frame_key, None, False)


def act(world: World, episodes: Episodes, episode_id: str, action: Action, step: int | None) -> EpisodeStep:
    """Take one action, render, store the frame, then commit the new state (compare-and-set).

    With ``step``: a replay of the last action (its step and action) answers the same without
    acting again (a retry after a lost reply); another step is a 409 STEP_MISMATCH."""
    with episodes.lock(episode_id):
        stored = episodes.load(episode_id)
        state, last = stored.state, stored.last
        if step is not None and step != state.step:
            if last is not None and step == state.step - 1 and last.action == action:
                frame_key = keys.frame(frame_id(episode_id, state.step))
                return world.step_response(state, frame_key, action, last.collided)
            raise step_mismatch(episode_id, step, state.step)
        new_state, collided = world.advance(state, action)
        frame_key = _store_frame(world, episodes, new_state)
        episodes.save(new_state, stored.version, LastAction(action, collided))  # 409 if the lock expired
    return world.step_response(new_state, frame_key, action, collided)


def _store_frame(world: World, episodes: Episodes, state: EpisodeState) -> str:
    obs = world.observe(state)
    return episodes.put_frame(state, obs, world.frame_meta(state, obs))


def _arrays(obs: Observation) -> dict[str, Any]:
    return {"rgb": obs.rgb, "depth": obs.depth_m, "semantic": obs.semantic}


# -- Redis ---------------------------------------------------------------------------------
_RELEASE = "if redis.call('GET', KEYS[1]) == ARGV[1] then return redis.call('DEL', KEYS[1]) end return 0"


class RedisEpisodes:
    """Episodes in Redis (the service). ``frame_ttl_s``: frames' own TTL (None: the store's)."""

    def __init__(self, store: Store, lock_ttl_s: float, frame_ttl_s: int | None = None) -> None:
        self.store = store
        self.lock_ttl_s = lock_ttl_s
        self.frames = Store(store.redis, frame_ttl_s) if frame_ttl_s is not None else store

    def exists(self, episode_id: str) -> bool:
        return self.store.get_versioned(keys.episode(episode_id, STATE_PART)).version != 0

    def load(self, episode_id: str) -> StoredEpisode:
        current = self.store.get_versioned(keys.episode(episode_id, STATE_PART))
        if current.version == 0 or STATE_FIELD not in current.fields:
            raise unknown_episode(episode_id)
        last = None
        if LAST_FIELD in current.fields:
            answer = json.loads(current.fields[LAST_FIELD])
            last = LastAction(Action(answer["action"]), bool(answer["collided"]))
        state = EpisodeState.from_json(json.loads(current.fields[STATE_FIELD]))
        return StoredEpisode(state, current.version, last)

    def save(self, state: EpisodeState, expected_version: int, last: LastAction | None) -> None:
        key = keys.episode(state.episode_id, STATE_PART)
        fields = {STATE_FIELD: json.dumps(state.to_json()).encode()}
        if last is not None:
            fields[LAST_FIELD] = json.dumps({"action": last.action.value, "collided": last.collided}).encode()
        self.store.put_versioned(key, expected_version, fields)

    def put_frame(self, state: EpisodeState, obs: Observation, meta: dict[str, Any]) -> str:
        return self.frames.put_frame(frame_id(state.episode_id, state.step), _arrays(obs), meta)

    @contextmanager
    def lock(self, episode_id: str) -> Iterator[None]:
        """The compare-and-set of the state alone would still let the loser overwrite the
        winner's frame (frames are keyed by episode and step), so the whole step runs under
        this short-lived lock."""
        key = keys.episode(episode_id, LOCK_PART)
        token = uuid.uuid4().hex
        try:
            acquired = self.store.redis.set(key, token, nx=True, px=int(self.lock_ttl_s * 1000))
        except redis.RedisError as exc:
            raise StoreUnavailableError(str(exc) or type(exc).__name__) from None
        if not acquired:
            raise _busy(episode_id)
        try:
            yield
        finally:
            with suppress(redis.RedisError):  # expires by itself if Redis is gone
                self.store.redis.eval(_RELEASE, 1, key, token)


# -- memory --------------------------------------------------------------------------------
class MemoryEpisodes:
    """Episodes in a dict (the in-process client); frames in ``store`` if given, else the last
    :data:`MAX_MEMORY_FRAMES` in memory (:meth:`frame`)."""

    def __init__(self, store: Store | None = None) -> None:
        self.store = store
        self._episodes: dict[str, StoredEpisode] = {}
        self._frames: OrderedDict[str, tuple[Observation, dict[str, Any]]] = OrderedDict()
        self._lock = threading.Lock()
        self._busy: dict[str, threading.Lock] = {}

    def exists(self, episode_id: str) -> bool:
        with self._lock:
            return episode_id in self._episodes

    def load(self, episode_id: str) -> StoredEpisode:
        with self._lock:
            stored = self._episodes.get(episode_id)
        if stored is None:
            raise unknown_episode(episode_id)
        return stored

    def save(self, state: EpisodeState, expected_version: int, last: LastAction | None) -> None:
        with self._lock:
            current = self._episodes.get(state.episode_id)
            version = current.version if current is not None else 0
            if version != expected_version:
                raise ConflictError(
                    f"episode {state.episode_id!r}: version {version}, not {expected_version}"
                )
            self._episodes[state.episode_id] = StoredEpisode(state, version + 1, last)

    def put_frame(self, state: EpisodeState, obs: Observation, meta: dict[str, Any]) -> str:
        fid = frame_id(state.episode_id, state.step)
        if self.store is not None:
            return self.store.put_frame(fid, _arrays(obs), meta)
        key = keys.frame(fid)
        with self._lock:
            self._frames[key] = (obs, meta)
            while len(self._frames) > MAX_MEMORY_FRAMES:
                self._frames.popitem(last=False)
        return key

    def frame(self, frame_key: str) -> tuple[Observation, dict[str, Any]]:
        try:
            return self._frames[keys.frame(keys.frame_id_of(frame_key))]
        except KeyError:
            raise KeyNotFoundError(frame_key, "frame") from None

    @contextmanager
    def lock(self, episode_id: str) -> Iterator[None]:
        with self._lock:
            busy = self._busy.setdefault(episode_id, threading.Lock())
        if not busy.acquire(blocking=False):
            raise _busy(episode_id)
        try:
            yield
        finally:
            busy.release()
            with self._lock:  # no lock kept for an id that never became an episode
                if episode_id not in self._episodes:
                    self._busy.pop(episode_id, None)
