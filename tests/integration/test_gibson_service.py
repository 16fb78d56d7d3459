"""A Gibson house served by a real uvicorn sim with a real redis-server: the server imports the
shared SemExp file on first use, runs a generated episode from the same start as the in-process
episode generator, and reports the Gibson protocol."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from objnav.clients.sim import SimClient
from objnav.contracts.common import Action
from objnav.contracts.gibson import GIBSON_PROTOCOL
from objnav.errors import ObjnavError
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.sim.core.geodesic import distance_at
from services.sim.gibson.episodes import HouseTasks, generate_episodes
from services.sim.gibson.settings import GibsonSettings

pytestmark = pytest.mark.integration
SCENE = "gibson:Hanson"


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("gibson-scenes")


@pytest.fixture(scope="module")
def service(
    redis_server: RedisServer, scene_dir: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[SimClient]:
    env = {"OBJNAV_SIM_REDIS_URL": redis_server.url, "OBJNAV_SIM_GIBSON_SCENE_DIR": str(scene_dir)}
    proc = ServiceProcess("sim", env, free_port(), tmp_path_factory.mktemp("logs"))
    try:
        proc.wait_responding(timeout_s=120)
        with httpx.Client(base_url=proc.url, timeout=120.0) as http:
            client = SimClient(http)
            wait_until(lambda: client.readiness()["ready"], 120, "sim ready")
            yield client
    finally:
        proc.stop()


def test_generated_episode_runs_as_generated(service: SimClient, scene_dir: Path) -> None:
    info = service.scene(SCENE)  # imports the data folder into scene_dir on the server
    assert info.kind == "gibson" and (scene_dir / "Hanson" / "house.json").is_file()
    houses = HouseTasks(GibsonSettings(scene_dir=scene_dir))
    episode = generate_episodes([SCENE], seed=11, per_house=1, houses=houses)[0]
    assert episode.goal in info.goal_categories
    step = service.create_episode(SCENE, episode.goal, episode.episode_index)
    _, task = houses.get(SCENE)
    expected_start_m = distance_at(
        task.goal_field(episode.goal)[1], task.navgrid.frame, episode.start.x_m, episode.start.y_m
    )
    for action in (Action.TURN_RIGHT, Action.MOVE_FORWARD, Action.STOP):
        step = service.act(step.episode_id, action)
    m = service.metrics(step.episode_id)
    assert m.protocol == GIBSON_PROTOCOL and m.done
    assert m.geodesic_start_m == pytest.approx(expected_start_m)


def test_unknown_house_is_a_typed_404(service: SimClient) -> None:
    with pytest.raises(ObjnavError) as exc:
        service.create_episode("gibson:Atlantis", "bed", 0)
    assert exc.value.code == "UNKNOWN_SCENE" and "Allensville" in exc.value.message
