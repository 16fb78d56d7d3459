"""The planner as a real uvicorn process with a real redis-server: an episode over HTTP.

Two planner processes serve alternate steps of one episode (the stuck state lives in
Redis, the distance-field cache in each process), and the answers match the in-process
client's step for step.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from objnav import keys
from objnav.clients.planner import PlannerClient
from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import Goal, GoalKind, PlanRequest, PlanStatus
from objnav.geometry import MapGeometry
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.planner.local import LocalPlannerClient
from tests.unit.planner.kinematics import step

pytestmark = pytest.mark.integration
GEO = MapGeometry()  # the full 960 x 960 map
C = GEO.size_cells // 2


@pytest.fixture(scope="module")
def planners(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Store, list[PlannerClient]]]:
    redis = RedisServer()
    redis.start()
    log_dir: Path = tmp_path_factory.mktemp("planner-logs")
    env = {"OBJNAV_PLANNER_REDIS_URL": redis.url}
    procs = [ServiceProcess("planner", env, free_port(), log_dir) for _ in range(2)]
    https: list[httpx.Client] = []
    try:
        for proc in procs:
            proc.wait_responding(60.0)
            http = httpx.Client(base_url=proc.url, timeout=30.0)
            https.append(http)
            wait_until(lambda h=http: h.get("/readyz").status_code == 200, 30.0, "planner ready")
        client = connect(redis.url)
        yield Store(client, ttl_s=600), [PlannerClient(h) for h in https]
        client.close()
    finally:
        for http in https:
            http.close()
        for proc in procs:
            proc.stop()
        redis.stop()


def house() -> LayoutMap:
    layout = LayoutMap.empty(GEO)
    layout.obstacle[C - 60, C - 80 : C + 80] = True
    layout.obstacle[C + 60, C - 80 : C + 80] = True
    layout.obstacle[C - 60 : C + 61, C + 30] = True
    layout.obstacle[C + 20 : C + 40, C + 30] = False  # a door
    return layout


def test_two_replicas_share_an_episode_and_agree_with_the_local_client(
    planners: tuple[Store, list[PlannerClient]],
) -> None:
    store, clients = planners
    layout = house()
    store.update_versioned(keys.episode("int-1", MAP_PART), lambda _: layout.to_fields())
    local = LocalPlannerClient(lambda _: (layout, 1))
    goal = Goal(kind=GoalKind.OBJECT, cells=[(C - 10, C + 60)])
    pose, collided = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0), False
    for k in range(120):
        body = PlanRequest(episode_id="int-1", pose=pose, goal=goal, collided=collided)
        remote = clients[k % 2].plan(body)
        mine = local.plan(body)
        assert remote.action == mine.action and remote.status == mine.status
        assert remote.short_term_goal_cell == mine.short_term_goal_cell
        if remote.action in (None, Action.STOP):
            break
        pose, collided = step(layout.obstacle, GEO, pose, remote.action)
    assert remote.action == Action.STOP and remote.status == PlanStatus.REACHED
    assert pose.x_m > 1.5, "went through the door to the far room"
    png = clients[0].debug_png("int-1")
    assert png.startswith(b"\x89PNG")
