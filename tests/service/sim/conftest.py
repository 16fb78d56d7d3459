"""One simulator app and one store per test module (building scenes is the slow part)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from objnav.store import Store, connect
from objnav.testing import RedisServer
from services.sim.app import create_app
from services.sim.settings import SimSettings


@pytest.fixture(scope="module")
def client(redis_server: RedisServer) -> Iterator[TestClient]:
    with TestClient(create_app(SimSettings(redis_url=redis_server.url))) as c:
        yield c


@pytest.fixture(scope="module")
def store(redis_server: RedisServer) -> Iterator[Store]:
    conn = connect(redis_server.url)
    yield Store(conn, ttl_s=600)
    conn.close()
