"""The in-process store behaves like the Redis store for everything the cores use."""

from __future__ import annotations

import numpy as np
import pytest

from objnav.errors import ConflictError, KeyNotFoundError
from objnav.memory_store import MemoryStore
from objnav.store import Store


@pytest.fixture(params=["memory", "redis"])
def any_store(request: pytest.FixtureRequest) -> object:
    if request.param == "memory":
        return MemoryStore()
    return request.getfixturevalue("store")


def test_same_behaviour_on_both_stores(any_store: Store) -> None:
    depth = np.arange(12, dtype=np.float32).reshape(3, 4)
    key = any_store.put_frame("ep-s0000", {"depth": depth}, {"step": 0})
    np.testing.assert_array_equal(any_store.get_frame(key, ["depth"])["depth"], depth)
    assert any_store.get_frame_meta("ep-s0000") == {"step": 0}
    with pytest.raises(KeyNotFoundError):
        any_store.get_frame("missing", ["depth"])
    any_store.put_frame_channel(key, "rgb", np.zeros((3, 4, 3), np.uint8))
    assert set(any_store.get_frame_fields(key)) == {"depth", "rgb", "meta"}
    assert any_store.put_versioned("objnav:episode:e:map", 0, {"a": b"1"}) == 1
    with pytest.raises(ConflictError):
        any_store.put_versioned("objnav:episode:e:map", 0, {"a": b"2"})
    assert any_store.get_versioned("objnav:episode:e:map").fields == {"a": b"1"}
    any_store.put_json("objnav:episode:e:x", {"k": 1})
    assert any_store.get_json("objnav:episode:e:x") == {"k": 1}
    any_store.delete("objnav:episode:e:x")
    assert not any_store.exists("objnav:episode:e:x")
