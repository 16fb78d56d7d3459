"""Where an episode's mapping state lives: Redis (the service) or memory (the in-process client).

Redis layout, per episode (all with the episode TTL):

====================================================  ===============  ==============================
key                                                   type             holds
====================================================  ===============  ==============================
``keys.episode(id, "map")``                           versioned hash   :class:`~objnav.layout_map.LayoutMap`
                                                                       fields (``obstacle``, ``explored``,
                                                                       ``collision``, ``meta``) + ``version``
``keys.episode(id, "observations")``                  list             one JSON record per observation
                                                                       (frame key, pose, camera, FOV rays)
``keys.episode(id, "objects")``                       versioned hash   ``frames`` (JSON list of frame keys)
                                                                       and one JSON field per category
====================================================  ===============  ==============================

The map and its observation list change together in one Lua script: the same
compare-and-set on ``version`` as :meth:`objnav.store.Store.put_versioned`,
plus the ``RPUSH`` of the observation record, so a lost race or a failure
leaves both untouched and the list index always equals the map's count.
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

from objnav import keys
from objnav.errors import ConflictError
from objnav.layout_map import CHANNELS, MAP_PART, LayoutMap
from objnav.store import VERSION_FIELD, Store, Versioned, redis_errors
from services.mapper.core.episode import ObservationRecord
from services.mapper.core.objects import ObjectCells

OBSERVATIONS_PART = "observations"
OBJECTS_PART = "objects"
OBJECT_FRAMES_FIELD = "frames"
T = TypeVar("T")
V = TypeVar("V")

ObjectsUpdate = Callable[[dict[str, ObjectCells], list[str]], tuple[T, set[str]]]
"""Mutates (objects, frame_keys) in place; returns its result and the categories it changed."""

_COMMIT_SCRIPT = """
local current = redis.call('HGET', KEYS[1], 'version')
if (current or '0') ~= ARGV[1] then return -1 end
local new = tonumber(ARGV[1]) + 1
for i = 4, #ARGV, 2 do redis.call('HSET', KEYS[1], ARGV[i], ARGV[i + 1]) end
redis.call('HSET', KEYS[1], 'version', tostring(new))
redis.call('RPUSH', KEYS[2], ARGV[3])
redis.call('EXPIRE', KEYS[1], ARGV[2])
redis.call('EXPIRE', KEYS[2], ARGV[2])
return new
"""


class Episodes(Protocol):
    def load_map(self, episode_id: str, for_update: bool = False) -> tuple[int, LayoutMap | None]:
        """(version, map). ``for_update``: the caller changes the map before it commits it, so it
        gets its own copy; otherwise the map may be shared and must not be changed."""
        ...

    def commit_observation(
        self,
        episode_id: str,
        expected_version: int,
        layout: LayoutMap,
        channels: tuple[str, ...],
        record: ObservationRecord,
    ) -> int: ...

    def observations(self, episode_id: str) -> list[ObservationRecord]: ...

    def update_objects(self, episode_id: str, update: ObjectsUpdate[T]) -> T: ...

    def load_objects(self, episode_id: str) -> tuple[dict[str, ObjectCells], list[str]]: ...

    def delete(self, episode_id: str) -> bool: ...


def _objects_of(fields: dict[str, bytes]) -> tuple[dict[str, ObjectCells], list[str]]:
    frames = [str(k) for k in json.loads(fields.get(OBJECT_FRAMES_FIELD, b"[]"))]
    objects = {
        name: ObjectCells.from_json(json.loads(blob))
        for name, blob in fields.items()
        if name != OBJECT_FRAMES_FIELD
    }
    return objects, frames


RECORD_CACHE_EPISODES = 64
"""Episodes whose parsed observation records a replica keeps (about 200 KB each at 500 steps)."""
MAP_CACHE_EPISODES = 8
"""Episodes whose decoded map a replica keeps (2.8 MB each at 960 x 960 cells)."""


def _put_bounded(cache: OrderedDict[str, V], key: str, value: V, limit: int) -> None:
    """Store ``value`` as the newest entry; drop the oldest beyond ``limit``."""
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > limit:
        cache.popitem(last=False)


@dataclass(frozen=True)
class _Parsed:
    first: bytes | None
    last: bytes | None
    records: list[ObservationRecord]


class RedisEpisodes:
    """Episode state in Redis, shared by every mapper replica."""

    def __init__(self, store: Store, attempts: int = 8) -> None:
        self.store = store
        self.attempts = attempts
        self._commit = store.redis.register_script(_COMMIT_SCRIPT)
        self._records: OrderedDict[str, _Parsed] = OrderedDict()
        self._maps: OrderedDict[str, tuple[int, LayoutMap]] = OrderedDict()
        self._cache_lock = threading.Lock()

    @staticmethod
    def keys_of(episode_id: str) -> tuple[str, str, str]:
        return (
            keys.episode(episode_id, MAP_PART),
            keys.episode(episode_id, OBSERVATIONS_PART),
            keys.episode(episode_id, OBJECTS_PART),
        )

    def load_map(self, episode_id: str, for_update: bool = False) -> tuple[int, LayoutMap | None]:
        """The map this replica decoded last, if Redis still holds that version (one ``HGET``),
        else the stored map decoded. Each step reads the map three or four times (integrate,
        detections, objects, frontiers) and decoding its three 960 x 960 channels costs 2-5 ms
        (fresh pages for 2.8 MB), so only a change made elsewhere is decoded again. A shared map's
        arrays are read-only: a caller that changes one without ``for_update`` fails loudly."""
        key = keys.episode(episode_id, MAP_PART)
        with self._cache_lock:
            cached = self._maps.get(key)
        if cached is not None:
            with redis_errors():
                stored = self.store.redis.hget(key, VERSION_FIELD)
            if stored is not None and int(stored) == cached[0]:
                return cached[0], cached[1].copy() if for_update else cached[1]
        current = self.store.get_versioned(key)
        if current.version == 0:
            return 0, None
        layout = LayoutMap.from_fields(current.fields)
        self._remember_map(key, current.version, layout)
        return current.version, layout.copy() if for_update else layout

    def _remember_map(self, key: str, version: int, layout: LayoutMap) -> None:
        for name in CHANNELS:
            getattr(layout, name).flags.writeable = False
        with self._cache_lock:
            _put_bounded(self._maps, key, (version, layout), MAP_CACHE_EPISODES)

    def commit_observation(
        self,
        episode_id: str,
        expected_version: int,
        layout: LayoutMap,
        channels: tuple[str, ...],
        record: ObservationRecord,
    ) -> int:
        map_key, obs_key, _ = self.keys_of(episode_id)
        args: list[bytes | str] = [str(expected_version), str(self.store.ttl_s), json.dumps(record.to_json())]
        for name, value in layout.to_fields(channels).items():
            args += [name, value]
        with redis_errors():
            new_version = int(self._commit(keys=[map_key, obs_key], args=args))
        if new_version < 0:
            raise ConflictError(f"{map_key} changed concurrently", key=map_key, expected=expected_version)
        self._remember_map(map_key, new_version, layout)
        return new_version

    def observations(self, episode_id: str) -> list[ObservationRecord]:
        """All observation records, oldest first.

        The list only grows, so records parsed before are kept in a small per-process
        cache and only the new tail is fetched. The cache is trusted only if the stored
        first and last-cached records are still byte-identical (a deleted and restarted
        episode is re-read), so any replica still answers from Redis's truth.
        """
        key = keys.episode(episode_id, OBSERVATIONS_PART)
        cached = self._records.get(key)
        start = len(cached.records) if cached else 0
        with redis_errors():
            pipe = self.store.redis.pipeline(transaction=True)
            pipe.lindex(key, 0)
            pipe.lindex(key, max(start - 1, 0))
            pipe.lrange(key, start, -1)
            first, last, tail = pipe.execute()
        if cached is None or (first, last) != (cached.first, cached.last):
            if start:
                return self._reload(key)
            cached = _Parsed(first, first, [])
        records = cached.records + [ObservationRecord.from_json(json.loads(item)) for item in tail]
        self._remember(key, _Parsed(first, tail[-1] if tail else cached.last, records))
        return records

    def _reload(self, key: str) -> list[ObservationRecord]:
        self._records.pop(key, None)
        with redis_errors():
            raw: list[bytes] = self.store.redis.lrange(key, 0, -1)  # type: ignore[assignment]
        records = [ObservationRecord.from_json(json.loads(item)) for item in raw]
        if raw:
            self._remember(key, _Parsed(raw[0], raw[-1], records))
        return records

    def _remember(self, key: str, parsed: _Parsed) -> None:
        with self._cache_lock:
            _put_bounded(self._records, key, parsed, RECORD_CACHE_EPISODES)

    def update_objects(self, episode_id: str, update: ObjectsUpdate[T]) -> T:
        results: list[T] = []

        def apply(current: Versioned) -> dict[str, bytes]:
            objects, frames = _objects_of(current.fields)
            result, changed = update(objects, frames)
            results.append(result)
            fields = {name: json.dumps(objects[name].to_json()).encode() for name in changed}
            fields[OBJECT_FRAMES_FIELD] = json.dumps(frames).encode()
            return fields

        self.store.update_versioned(keys.episode(episode_id, OBJECTS_PART), apply, attempts=self.attempts)
        return results[-1]

    def load_objects(self, episode_id: str) -> tuple[dict[str, ObjectCells], list[str]]:
        return _objects_of(self.store.get_versioned(keys.episode(episode_id, OBJECTS_PART)).fields)

    def delete(self, episode_id: str) -> bool:
        existed = self.store.exists(keys.episode(episode_id, MAP_PART))
        self.store.delete(*self.keys_of(episode_id))
        with self._cache_lock:
            self._maps.pop(keys.episode(episode_id, MAP_PART), None)
        return existed



@dataclass
class _MemoryEpisode:
    version: int
    layout: LayoutMap
    records: list[ObservationRecord] = field(default_factory=list)
    objects: dict[str, ObjectCells] = field(default_factory=dict)
    object_frames: list[str] = field(default_factory=list)


class MemoryEpisodes:
    """Episode state in this process (no encoding): the in-process client's and the benchmark's baseline.

    ``load_map`` hands out the live map; the cores validate before they change it,
    so a rejected observation leaves it as it was.
    """

    def __init__(self) -> None:
        self._episodes: dict[str, _MemoryEpisode] = {}
        self._lock = threading.RLock()

    def load_map(self, episode_id: str, for_update: bool = False) -> tuple[int, LayoutMap | None]:
        keys.check_id(episode_id, "episode id")
        with self._lock:
            episode = self._episodes.get(episode_id)
            return (episode.version, episode.layout) if episode else (0, None)

    def commit_observation(
        self,
        episode_id: str,
        expected_version: int,
        layout: LayoutMap,
        channels: tuple[str, ...],
        record: ObservationRecord,
    ) -> int:
        with self._lock:
            episode = self._episodes.get(episode_id)
            version = episode.version if episode else 0
            if version != expected_version:
                raise ConflictError(f"episode {episode_id} changed concurrently", expected=expected_version)
            if episode is None:
                episode = self._episodes[episode_id] = _MemoryEpisode(0, layout)
            episode.layout = layout
            episode.version = version + 1
            episode.records.append(record)
            return episode.version

    def observations(self, episode_id: str) -> list[ObservationRecord]:
        with self._lock:
            episode = self._episodes.get(episode_id)
            return list(episode.records) if episode else []

    def update_objects(self, episode_id: str, update: ObjectsUpdate[T]) -> T:
        with self._lock:
            episode = self._episodes[episode_id]
            result, _ = update(episode.objects, episode.object_frames)
            return result

    def load_objects(self, episode_id: str) -> tuple[dict[str, ObjectCells], list[str]]:
        with self._lock:
            episode = self._episodes.get(episode_id)
            return (episode.objects, episode.object_frames) if episode else ({}, [])

    def delete(self, episode_id: str) -> bool:
        with self._lock:
            return self._episodes.pop(episode_id, None) is not None


ALL_CHANNELS = CHANNELS
