"""The Redis store against a real redis-server: frames, arrays, JSON, versioned updates, TTLs."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from objnav import keys
from objnav.encoding import ArraySpec
from objnav.errors import (
    ArraySpecMismatchError,
    ConflictError,
    KeyNotFoundError,
    ObjnavError,
    StoreUnavailableError,
)
from objnav.store import Store, connect
from objnav.testing import free_port


def test_frame_round_trip_with_meta_and_ttl(store: Store) -> None:
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    depth = np.random.default_rng(1).random((48, 64), dtype=np.float32) * 5
    key = store.put_frame("ep1-s0001", {"rgb": rgb, "depth": depth}, {"step": 1})
    assert key == "objnav:frame:ep1-s0001"
    got = store.get_frame(key, ["depth", "rgb"])
    np.testing.assert_array_equal(got["rgb"], rgb)
    np.testing.assert_array_equal(got["depth"], depth)
    assert store.get_frame_meta("ep1-s0001") == {"step": 1}
    assert 0 < store.redis.ttl(key) <= 600


def test_missing_frame_and_missing_channel_are_distinct_404s(store: Store) -> None:
    with pytest.raises(KeyNotFoundError, match="frame 'nope'"):
        store.get_frame("nope", ["rgb"])
    store.put_frame("f1", {"rgb": np.zeros((2, 2, 3), np.uint8)})
    with pytest.raises(KeyNotFoundError, match="frame channel"):
        store.get_frame("f1", ["depth"])


def test_frame_spec_is_enforced(store: Store) -> None:
    store.put_frame("f2", {"depth": np.zeros((4, 4), np.float64)})
    with pytest.raises(ArraySpecMismatchError):
        store.get_frame("f2", ["depth"], {"depth": ArraySpec("float32", (None, None))})


def test_invalid_ids_never_become_keys() -> None:
    for bad in ["", "a b", "../x", "x" * 200, "*"]:
        with pytest.raises(ObjnavError):
            keys.frame(bad)


def test_json_without_ttl_persists(store: Store) -> None:
    store.put_json(keys.run("r1", "summary"), {"sr": 0.5}, ttl_s=0)
    assert store.get_json(keys.run("r1", "summary")) == {"sr": 0.5}
    assert store.redis.ttl(keys.run("r1", "summary")) == -1


def test_versioned_compare_and_set(store: Store) -> None:
    key = keys.episode("e1", "map")
    assert store.get_versioned(key).version == 0
    assert store.put_versioned(key, 0, {"a": b"1"}) == 1
    with pytest.raises(ConflictError):
        store.put_versioned(key, 0, {"a": b"2"})
    assert store.get_versioned(key).fields == {"a": b"1"}


def test_concurrent_updates_lose_nothing(store: Store, redis_url: str) -> None:
    key = keys.episode("e2", "counter")

    def bump(current: object) -> dict[str, bytes]:
        value = int(current.fields.get("n", b"0"))  # type: ignore[attr-defined]
        return {"n": str(value + 1).encode()}

    def worker() -> None:
        client = connect(redis_url)
        own = Store(client, ttl_s=600)
        for _ in range(25):
            own.update_versioned(key, bump, attempts=200)
        client.close()

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert store.get_versioned(key).fields["n"] == b"100"


def test_failed_update_leaves_value_intact(store: Store) -> None:
    key = keys.episode("e3", "map")
    store.put_versioned(key, 0, {"a": b"kept"})

    def explode(_: object) -> dict[str, bytes]:
        raise ValueError("core failed")

    with pytest.raises(ValueError):
        store.update_versioned(key, explode)
    assert store.get_versioned(key).fields == {"a": b"kept"} and store.get_versioned(key).version == 1


def test_unreachable_redis_is_a_typed_503_quickly() -> None:
    client = connect(f"redis://127.0.0.1:{free_port()}/0", timeout_s=0.5)
    dead = Store(client, ttl_s=60)
    with pytest.raises(StoreUnavailableError) as info:
        dead.ping()
    assert info.value.status == 503
    assert "Redis unavailable" in info.value.message
