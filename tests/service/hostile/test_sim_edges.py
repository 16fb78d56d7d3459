"""Hostile scene ids and starts against the simulator app: typed 4xx, no file outside the scene folder."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from objnav.testing import RedisServer
from services.sim.app import create_app
from services.sim.settings import SimSettings


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A scene folder holding only symlinks out, and a folder outside it with a 'real' scene."""
    root = tmp_path_factory.mktemp("sim-hostile")
    scenes, outside = root / "scenes", root / "outside"
    scenes.mkdir()
    outside.mkdir()
    (outside / "evil.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (outside / "evil.json").write_text("{}")
    (scenes / "link.obj").symlink_to(outside / "evil.obj")
    (scenes / "link.json").symlink_to(outside / "evil.json")
    return scenes, outside


@pytest.fixture(scope="module")
def client(redis_server: RedisServer, folders: tuple[Path, Path]) -> Iterator[TestClient]:
    settings = SimSettings(redis_url=redis_server.url, scene_dir=folders[0])
    with TestClient(create_app(settings)) as test_client:
        yield test_client


def typed(response: object) -> tuple[int, str]:
    body = response.json()  # type: ignore[attr-defined]
    assert set(body["error"]) == {"code", "message", "details"}
    return response.status_code, body["error"]["code"]  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    "scene",
    [
        "file:" + "a" * 5000,  # was an OSError (file name too long): 500
        "file:/etc/passwd",
        "file://etc/passwd",
        "file:../outside/evil",
        "file:..",
        "file:a%2F..%2F..%2Fb",  # encoded slashes reach the route decoded
        "procgen:" + "9" * 11,
        "gibson:../../x",
        "nonsense",
    ],
)
def test_bad_scene_ids_are_422_on_the_scene_route(client: TestClient, scene: str) -> None:
    assert typed(client.get(f"/v1/scenes/{scene}")) == (422, "VALIDATION_ERROR")


@pytest.mark.parametrize("scene", ["file:" + "a" * 5000, "file:/etc/passwd", "file:../outside/evil"])
def test_bad_scene_ids_are_422_when_creating_episodes(client: TestClient, scene: str) -> None:
    answer = client.post("/v1/episodes", json={"scene": scene, "goal": "bed"})
    assert typed(answer) == (422, "VALIDATION_ERROR")


def test_a_symlink_out_of_the_scene_folder_is_an_unknown_scene_and_no_path_is_echoed(
    client: TestClient, folders: tuple[Path, Path]
) -> None:
    answer = client.get("/v1/scenes/file:link")
    assert typed(answer) == (404, "UNKNOWN_SCENE")
    text = answer.text
    assert (
        str(folders[0]) not in text
        and str(folders[1]) not in text
        and "/" not in answer.json()["error"]["message"]
    )


def test_a_missing_scene_does_not_echo_the_host_folder(
    client: TestClient, folders: tuple[Path, Path]
) -> None:
    answer = client.get("/v1/scenes/file:nothing-here")
    assert typed(answer) == (404, "UNKNOWN_SCENE")
    assert str(folders[0]) not in answer.text


@pytest.mark.parametrize("value", [1e308, -1e308, float("1e5")])
def test_a_huge_start_is_a_422(client: TestClient, value: float) -> None:
    start = {"x_m": value, "y_m": 0.0, "yaw_rad": 0.0}
    answer = client.post("/v1/episodes", json={"scene": "procgen:1", "goal": "bed", "start_scene": start})
    assert typed(answer) == (422, "VALIDATION_ERROR")


def test_goal_names_and_episode_ids_are_bounded(client: TestClient) -> None:
    assert typed(client.post("/v1/episodes", json={"scene": "procgen:1", "goal": "x" * 65})) == (
        422,
        "VALIDATION_ERROR",
    )
    answer = client.post("/v1/episodes", json={"scene": "procgen:1", "goal": "bed", "episode_id": "a b"})
    assert typed(answer) == (422, "VALIDATION_ERROR")
