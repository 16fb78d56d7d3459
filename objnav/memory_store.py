"""An in-process store with the interface of :class:`objnav.store.Store`, for the no-Redis path.

The orchestrator's in-process mode (every core called directly, no HTTP, no Redis) and
benchmarks' baselines share frames between the local clients through one of these.
Values are kept encoded exactly as in Redis, so both paths exercise the same codecs.
Time-to-live is not applied: the store lives as long as the episode runner.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from objnav import keys
from objnav.encoding import ArraySpec, decode_array, encode_array
from objnav.errors import ConflictError, KeyNotFoundError
from objnav.store import META_FIELD, VERSION_FIELD, Versioned


class MemoryStore:
    def __init__(self, ttl_s: int = 0) -> None:
        self.ttl_s = ttl_s
        self._values: dict[str, bytes] = {}
        self._hashes: dict[str, dict[str, bytes]] = {}
        self._lock = threading.Lock()

    def ping(self) -> None:
        return None

    # -- frames ---------------------------------------------------------------
    def put_frame(
        self,
        frame_id: str,
        arrays: Mapping[str, npt.NDArray[np.generic]],
        meta: Mapping[str, Any] | None = None,
    ) -> str:
        key = keys.frame(frame_id)
        fields = {name: encode_array(arr) for name, arr in arrays.items()}
        fields[META_FIELD] = json.dumps(dict(meta or {})).encode()
        with self._lock:
            self._hashes[key] = fields
        return key

    def get_frame(
        self, frame_key: str, channels: Sequence[str], specs: Mapping[str, ArraySpec] | None = None
    ) -> dict[str, npt.NDArray[np.generic]]:
        fields = self._frame(frame_key)
        out: dict[str, npt.NDArray[np.generic]] = {}
        for name in channels:
            if name not in fields:
                raise KeyNotFoundError(f"{frame_key}#{name}", "frame channel")
            out[name] = decode_array(fields[name], (specs or {}).get(name), name=name)
        return out

    def get_frame_fields(self, frame_key: str) -> dict[str, bytes]:
        key = keys.frame(keys.frame_id_of(frame_key))
        with self._lock:
            return dict(self._hashes.get(key, {}))

    def put_frame_channel(self, frame_key: str, channel: str, array: npt.NDArray[np.generic]) -> None:
        self.put_frame_channel_encoded(frame_key, channel, encode_array(array))

    def put_frame_channel_encoded(self, frame_key: str, channel: str, blob: bytes) -> None:
        key = keys.frame(keys.frame_id_of(frame_key))
        with self._lock:
            fields = self._hashes.setdefault(key, {META_FIELD: b"{}"})
            if channel in fields:
                raise ConflictError(f"frame {frame_key!r} already has a {channel!r} channel", channel=channel)
            fields[channel] = blob

    def get_frame_meta(self, frame_key: str) -> dict[str, Any]:
        meta: dict[str, Any] = json.loads(self._frame(frame_key)[META_FIELD])
        return meta

    def _frame(self, frame_key: str) -> dict[str, bytes]:
        key = keys.frame(keys.frame_id_of(frame_key))
        with self._lock:
            fields = self._hashes.get(key)
        if fields is None:
            raise KeyNotFoundError(frame_key, "frame")
        return fields

    # -- plain values ---------------------------------------------------------
    def exists(self, key: str) -> bool:
        with self._lock:
            return key in self._values or key in self._hashes

    def put_array(self, key: str, array: npt.NDArray[np.generic], ttl_s: int | None = None) -> None:
        with self._lock:
            self._values[key] = encode_array(array)

    def get_array(self, key: str, spec: ArraySpec | None = None) -> npt.NDArray[np.generic]:
        with self._lock:
            blob = self._values.get(key)
        if blob is None:
            raise KeyNotFoundError(key)
        return decode_array(blob, spec, name=key)

    def put_json(self, key: str, value: Any, ttl_s: int | None = None) -> None:
        with self._lock:
            self._values[key] = json.dumps(value).encode()

    def get_json(self, key: str) -> Any:
        with self._lock:
            blob = self._values.get(key)
        if blob is None:
            raise KeyNotFoundError(key)
        return json.loads(blob)

    def delete(self, *keys_: str) -> None:
        with self._lock:
            for key in keys_:
                self._values.pop(key, None)
                self._hashes.pop(key, None)

    # -- versioned values -------------------------------------------------------
    def get_versioned(self, key: str) -> Versioned:
        with self._lock:
            fields = dict(self._hashes.get(key, {}))
        version = int(fields.pop(VERSION_FIELD, b"0"))
        return Versioned(version, fields)

    def put_versioned(
        self, key: str, expected_version: int, fields: Mapping[str, bytes], ttl_s: int | None = None
    ) -> int:
        with self._lock:
            current = self._hashes.setdefault(key, {})
            if int(current.get(VERSION_FIELD, b"0")) != expected_version:
                raise ConflictError(f"{key} changed concurrently", key=key, expected=expected_version)
            current.update(fields)
            current[VERSION_FIELD] = str(expected_version + 1).encode()
            return expected_version + 1

    def update_versioned(
        self, key: str, update: Callable[[Versioned], Mapping[str, bytes]], attempts: int = 8
    ) -> int:
        for _ in range(attempts):
            current = self.get_versioned(key)
            try:
                return self.put_versioned(key, current.version, update(current))
            except ConflictError:
                continue
        raise ConflictError(f"{key}: gave up after {attempts} concurrent updates", key=key)
