"""Exploration through real services: sim frames -> mapper service -> frontier -> planner service.

The simulator (in-process) writes frames to a real redis-server; a real mapper process
integrates them and a real planner process plans on the map the mapper stored (the
``keys.episode(id, "map")`` contract). After a 360-degree turn the agent follows the
planner toward the best frontier, integrating every frame, and must get there.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import httpx
import pytest

from objnav.clients.mapper import MapperClient
from objnav.clients.planner import PlannerClient
from objnav.contracts.common import Action
from objnav.contracts.planner import Goal, GoalKind, PlanRequest, PlanStatus
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until

pytestmark = pytest.mark.integration
MAX_STEPS = 80


@pytest.fixture(scope="module")
def redis() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def services(
    redis: RedisServer, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[MapperClient, PlannerClient]]:
    logs = tmp_path_factory.mktemp("loop-logs")
    processes = [
        ServiceProcess(name, {f"OBJNAV_{name.upper()}_REDIS_URL": redis.url}, free_port(), logs)
        for name in ("mapper", "planner")
    ]
    try:
        clients = []
        for process in processes:
            process.wait_responding(120)
            http = httpx.Client(base_url=process.url, timeout=60)
            wait_until(lambda h=http: h.get("/readyz").status_code == 200, 60, f"{process.name} ready")
            clients.append(http)
        yield MapperClient(clients[0]), PlannerClient(clients[1])
        for http in clients:
            http.close()
    finally:
        for process in processes:
            process.stop()


def test_the_agent_reaches_the_best_frontier(
    redis: RedisServer, services: tuple[MapperClient, PlannerClient]
) -> None:
    sim_local = pytest.importorskip("services.sim.local")
    mapper, planner = services
    sim = sim_local.LocalSimClient(store=Store(connect(redis.url), ttl_s=600))
    episode = "loop-procgen-3"
    try:
        step = sim.create_episode("procgen:3", "bed", 0, episode)
        mapper.integrate(episode, step.frame_key, step.pose)
        for _ in range(11):
            step = sim.act(episode, Action.TURN_LEFT)
            mapper.integrate(episode, step.frame_key, step.pose)
        explored_before = mapper.layout_map(episode).explored.sum()
        best = mapper.frontiers(episode).frontiers[0]
        goal = Goal(kind=GoalKind.FRONTIER, cells=[best.cell])
        status, steps, collisions = PlanStatus.MOVING, 0, 0
        while steps < MAX_STEPS:
            plan = planner.plan(
                PlanRequest(episode_id=episode, pose=step.pose, goal=goal, collided=step.collided)
            )
            status = plan.status
            if status != PlanStatus.MOVING or plan.action is None:
                break
            step = sim.act(episode, plan.action)
            collisions += int(step.collided)
            mapper.integrate(episode, step.frame_key, step.pose, collided=step.collided)
            steps += 1
    finally:
        sim.close()
    assert status == PlanStatus.REACHED, f"{status} after {steps} steps"
    assert math.hypot(step.pose.x_m - best.x_m, step.pose.y_m - best.y_m) < 0.25 + 0.5  # reach + goal region
    assert mapper.layout_map(episode).explored.sum() > explored_before  # new space seen on the way
    assert collisions <= 3
