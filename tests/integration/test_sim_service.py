"""The simulator as a real uvicorn process with a real redis-server, through its typed client,
and the in-process client giving the same answers and frames."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import numpy as np
import pytest

from objnav.clients.sim import SimClient
from objnav.contracts.common import Action
from objnav.errors import ObjnavError
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.sim.local import LocalSimClient
from services.sim.settings import SimSettings

pytestmark = pytest.mark.integration
SCENE = "procgen:100004"
ACTIONS = [
    Action.TURN_LEFT,
    Action.MOVE_FORWARD,
    Action.LOOK_DOWN,
    Action.MOVE_FORWARD,
    Action.TURN_RIGHT,
    Action.MOVE_FORWARD,
    Action.LOOK_UP,
    Action.STOP,
]


@pytest.fixture(scope="module")
def service(redis_server: RedisServer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimClient]:
    env = {"OBJNAV_SIM_REDIS_URL": redis_server.url}
    proc = ServiceProcess("sim", env, free_port(), tmp_path_factory.mktemp("logs"))
    try:
        proc.wait_responding(timeout_s=120)
        with httpx.Client(base_url=proc.url, timeout=60.0) as http:
            client = SimClient(http)
            wait_until(lambda: client.readiness()["ready"], 120, "sim ready")
            yield client
    finally:
        proc.stop()


@pytest.fixture(scope="module")
def store(redis_server: RedisServer) -> Iterator[Store]:
    conn = connect(redis_server.url)
    yield Store(conn, ttl_s=600)
    conn.close()


def test_an_episode_over_http_matches_the_in_process_client(service: SimClient, store: Store) -> None:
    assert service.readiness()["info"]["renderer"] in ("egl", "tiny")
    remote = [service.create_episode(SCENE, "chair", 2)]
    remote += [service.act(remote[0].episode_id, a) for a in ACTIONS]
    assert remote[-1].done and [s.step for s in remote] == list(range(len(ACTIONS) + 1))
    with pytest.raises(ObjnavError) as err:
        service.act(remote[0].episode_id, Action.STOP)
    assert err.value.code == "EPISODE_DONE"

    local = LocalSimClient(SimSettings(), store=store)
    try:
        mine = [local.create_episode(SCENE, "chair", 2)]
        mine += [local.act(mine[0].episode_id, a) for a in ACTIONS]
        for a, b in zip(remote, mine, strict=True):
            assert (a.step, a.pose, a.collided, a.done) == (b.step, b.pose, b.collided, b.done)
            fa = store.get_frame(a.frame_key, ["rgb", "semantic"])
            fb = store.get_frame(b.frame_key, ["rgb", "semantic"])
            np.testing.assert_array_equal(fa["semantic"], fb["semantic"])
            np.testing.assert_array_equal(fa["rgb"], fb["rgb"])
        m_remote, m_local = service.metrics(remote[0].episode_id), local.metrics(mine[0].episode_id)
        assert m_remote.model_dump(exclude={"episode_id"}) == m_local.model_dump(exclude={"episode_id"})
        assert service.scene(SCENE) == local.scene(SCENE)
        assert service.topdown_png(remote[0].episode_id)[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        local.close()


def test_typed_errors_through_the_client(service: SimClient) -> None:
    with pytest.raises(ObjnavError) as err:
        service.create_episode("procgen:1", "unicorn")
    assert err.value.code == "UNKNOWN_GOAL"
    with pytest.raises(ObjnavError) as err:
        service.metrics("no-such-episode")
    assert err.value.code == "UNKNOWN_EPISODE"
