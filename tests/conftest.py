"""Shared fixtures: a real redis-server for the session, flushed before each test that uses it."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import redis

from objnav.native import preload_before_egl
from objnav.store import Store, connect
from objnav.testing import RedisServer

# Tests of the sim (EGL) and of torch models share this process: triton must load first.
preload_before_egl()


@pytest.fixture(scope="session")
def redis_server() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


@pytest.fixture
def redis_url(redis_server: RedisServer) -> str:
    client = redis.Redis.from_url(redis_server.url)
    client.flushdb()
    client.close()
    return redis_server.url


@pytest.fixture
def store(redis_url: str) -> Iterator[Store]:
    client = connect(redis_url)
    yield Store(client, ttl_s=600)
    client.close()
