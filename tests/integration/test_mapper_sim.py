"""A simulated 360-degree turn through the real mapper service finds the start room's doorways.

The simulator (in-process) renders a generated house and writes its frames to a real
redis-server; a real uvicorn mapper integrates them and answers ``GET frontiers``. The
house's floor plan (world frame) says where the doorways are: every frontier must lie
either beyond one of them (seen through it from the agent) or inside the start room (the
edge of the 5 m vision range), and when a doorway is within 4 m one must lie behind it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from objnav.clients.mapper import MapperClient
from objnav.contracts.common import Action
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until

pytestmark = pytest.mark.integration
SCENES = ("procgen:3", "procgen:11")
"""procgen:3 starts in a living room with doorways 2-3 m away; procgen:11 in a 5 x 12 m living
room whose only doorway is farther than the vision range (its frontier is the 5 m edge)."""
NEAR_DOOR_M = 4.0
DOOR_MARGIN_M = 0.3
"""How far from a doorway the line of sight to a frontier may pass (cells, wall thickness)."""


@pytest.fixture(scope="module")
def redis() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def mapper(redis: RedisServer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[MapperClient]:
    env = {"OBJNAV_MAPPER_REDIS_URL": redis.url, "OBJNAV_MAPPER_LOG_LEVEL": "warning"}
    process = ServiceProcess("mapper", env, free_port(), tmp_path_factory.mktemp("mapper-logs"))
    try:
        process.wait_responding(120)
        with httpx.Client(base_url=process.url, timeout=30) as http:
            wait_until(lambda: http.get("/readyz").status_code == 200, 60, "mapper ready")
            yield MapperClient(http)
    finally:
        process.stop()


def segment_distance_m(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(px - (ax + t * dx), py - (ay + t * dy))


@pytest.mark.parametrize("scene", SCENES)
def test_turn_in_place_finds_frontiers_through_the_doorways(
    scene: str, redis: RedisServer, mapper: MapperClient
) -> None:
    sim_local = pytest.importorskip("services.sim.local")
    procgen = pytest.importorskip("services.sim.core.procgen")
    store = Store(connect(redis.url), ttl_s=600)
    sim = sim_local.LocalSimClient(store=store)
    episode = f"turn-{scene.replace(':', '-')}"
    step = sim.create_episode(scene, "bed", 0, episode)
    frame_keys = [step.frame_key]
    mapper.integrate(episode, step.frame_key, step.pose)
    for _ in range(11):  # 12 x 30 degrees
        step = sim.act(episode, Action.TURN_LEFT)
        assert not step.collided
        mapper.integrate(episode, step.frame_key, step.pose, collided=step.collided)
        frame_keys.append(step.frame_key)
    assert abs(step.pose.x_m) < 1e-6 and abs(step.pose.y_m) < 1e-6
    start = sim.state(episode).start  # ground truth for the check only: world pose of the start
    sim.close()

    frontiers = mapper.frontiers(episode)
    assert frontiers.observations == 12
    assert frontiers.frontiers, "a room with doorways must show frontiers after a full turn"

    layout, _, _ = procgen.plan_house(procgen.parse_seed(scene))
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    doors = []
    for door in layout.doors:  # world -> episode frame (as the sim's GPS + compass)
        dx, dy = door.center_xy[0] - start.x_m, door.center_xy[1] - start.y_m
        doors.append(((c * dx + s * dy, -s * dx + c * dy), door.width_m / 2))
    room = next(
        r.rect
        for r in layout.rooms
        if r.rect.x0 <= start.x_m <= r.rect.x1 and r.rect.y0 <= start.y_m <= r.rect.y1
    )
    for frontier in frontiers.frontiers:
        sight = ((0.0, 0.0), (frontier.x_m, frontier.y_m))
        through_door = (
            min(segment_distance_m(centre, *sight) - half for centre, half in doors) <= DOOR_MARGIN_M
        )
        wx = start.x_m + c * frontier.x_m - s * frontier.y_m
        wy = start.y_m + s * frontier.x_m + c * frontier.y_m
        in_start_room = room.x0 <= wx <= room.x1 and room.y0 <= wy <= room.y1  # the 5 m vision edge
        assert through_door or in_start_room, (
            f"{frontier.id} at ({frontier.x_m}, {frontier.y_m}) seen through a wall"
        )
        assert 0.5 < frontier.distance_m < 5.0
        assert frontier.observation_keys and set(frontier.observation_keys) <= set(frame_keys)
    near_doors = [(centre, half) for centre, half in doors if math.hypot(*centre) < NEAR_DOOR_M]
    if near_doors:  # a doorway in view range: the turn must see through it
        assert any(
            min(segment_distance_m(centre, (0.0, 0.0), (f.x_m, f.y_m)) - half for centre, half in near_doors)
            <= DOOR_MARGIN_M
            for f in frontiers.frontiers
        ), "no frontier behind a doorway"
    png = mapper.map_png(episode)
    assert png.startswith(b"\x89PNG")


def test_cli_saves_the_picture_and_prints_frontiers(
    mapper: MapperClient, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from objnav.cli import main

    episodes = [f"turn-{scene.replace(':', '-')}" for scene in SCENES]
    if mapper.http.get(f"/v1/episodes/{episodes[0]}/frontiers").status_code != 200:
        pytest.skip("needs the episode of the turn test")
    url = str(mapper.http.base_url)
    out = tmp_path / "map.png"
    for argv in (
        ["mapper", "png", episodes[0], "-o", str(out), "--url", url],
        ["mapper", "frontiers", episodes[0], "--url", url],
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 0
    assert out.read_bytes().startswith(b"\x89PNG")
    assert '"frontiers"' in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(["mapper", "frontiers", "no-such-episode", "--url", url])
    assert exit_info.value.code == 2  # EXIT_REFUSED: a typed error
