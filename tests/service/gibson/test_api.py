"""Gibson scenes through the simulator's REST API in-process, against a real Redis."""

from __future__ import annotations

import json
from pathlib import Path

from fastapi.testclient import TestClient

from objnav.contracts.gibson import GIBSON_PROTOCOL
from objnav.contracts.sim import ConvertedEpisode, EpisodeMetrics, EpisodeStep
from objnav.store import Store
from services.sim.gibson.episodes import (
    HouseTasks,
    generate_episodes,
    read_habitat_episodes,
    write_habitat_episodes,
)

SCENE = "gibson:Allensville"


def _error(response: object, status: int, code: str) -> None:
    assert response.status_code == status, response.text  # type: ignore[attr-defined]
    assert response.json()["error"]["code"] == code  # type: ignore[attr-defined]


def test_episode_over_http_reports_the_gibson_protocol(client: TestClient) -> None:
    r = client.post("/v1/episodes", json={"scene": SCENE, "goal": "bed", "episode_index": 7})
    assert r.status_code == 201, r.text
    step = EpisodeStep.model_validate(r.json())
    for action in ("turn_left", "move_forward", "stop"):
        r = client.post(f"/v1/episodes/{step.episode_id}/actions", json={"action": action})
        assert r.status_code == 200, r.text
    m = EpisodeMetrics.model_validate(client.get(f"/v1/episodes/{step.episode_id}/metrics").json())
    assert m.protocol == GIBSON_PROTOCOL and m.done and m.stopped
    assert 1.5 <= m.geodesic_start_m <= 100.0
    assert m.success == (m.distance_to_goal_m == 0.0)
    info = client.get(f"/v1/scenes/{SCENE}").json()
    assert info["kind"] == "gibson" and info["goal_categories"] == [
        "chair",
        "couch",
        "potted plant",
        "bed",
        "toilet",
    ]
    png = client.get(f"/v1/episodes/{step.episode_id}/topdown.png")
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"


def test_procgen_metrics_keep_their_protocol(client: TestClient) -> None:
    eid = client.post("/v1/episodes", json={"scene": "procgen:3", "goal": "bed"}).json()["episode_id"]
    client.post(f"/v1/episodes/{eid}/actions", json={"action": "stop"})
    assert client.get(f"/v1/episodes/{eid}/metrics").json()["protocol"] == "objnav-procgen"


def test_bad_gibson_requests_are_typed_and_store_nothing(client: TestClient, store: Store) -> None:
    before = sorted(store.redis.keys("objnav:*"))
    post = lambda **body: client.post("/v1/episodes", json={"scene": SCENE, "goal": "bed", **body})  # noqa: E731
    _error(post(scene="gibson:Atlantis"), 404, "UNKNOWN_SCENE")
    _error(post(scene="gibson:Allensville/2"), 404, "UNKNOWN_SCENE")
    _error(post(scene="gibson:../etc"), 422, "VALIDATION_ERROR")
    _error(post(goal="tv"), 422, "GOAL_NOT_IN_SCENE")
    _error(client.get("/v1/scenes/gibson:Atlantis"), 404, "UNKNOWN_SCENE")
    assert sorted(store.redis.keys("objnav:*")) == before


def test_scene_info_takes_a_floor_index(client: TestClient) -> None:
    with_floor = client.get(f"/v1/scenes/{SCENE}/0")
    assert with_floor.status_code == 200, with_floor.text
    assert with_floor.json()["goal_categories"] == client.get(f"/v1/scenes/{SCENE}").json()["goal_categories"]
    _error(client.get(f"/v1/scenes/{SCENE}/7"), 404, "UNKNOWN_SCENE")


def test_an_episode_files_start_runs_as_given(client: TestClient, store: Store, tmp_path: Path) -> None:
    houses = HouseTasks()
    generated = generate_episodes([SCENE], seed=2, per_house=1, houses=houses)[0]
    path = tmp_path / "one.json.gz"
    write_habitat_episodes(path, [generated], houses)
    given = read_habitat_episodes(path, houses)[0]
    start = {"x_m": given.start.x_m, "y_m": given.start.y_m, "yaw_rad": given.start.yaw_rad}
    r = client.post("/v1/episodes", json={"scene": SCENE, "goal": given.goal, "start_scene": start})
    assert r.status_code == 201, r.text
    m = EpisodeMetrics.model_validate(client.get(f"/v1/episodes/{r.json()['episode_id']}/metrics").json())
    assert m.start_scene is not None and m.start_scene.model_dump() == start
    assert m.protocol == GIBSON_PROTOCOL and 1.5 <= m.geodesic_start_m <= 100.0
    before = sorted(store.redis.keys("objnav:*"))
    off = {**start, "x_m": start["x_m"] + 100.0}
    _error(
        client.post("/v1/episodes", json={"scene": SCENE, "goal": "bed", "start_scene": off}),
        422,
        "START_NOT_NAVIGABLE",
    )
    _error(
        client.post("/v1/episodes", json={"scene": SCENE, "goal": "tv", "start_scene": start}),
        422,
        "GOAL_NOT_IN_SCENE",
    )
    assert sorted(store.redis.keys("objnav:*")) == before


def test_the_simulator_converts_a_habitat_episode_into_its_scene_frame(
    client: TestClient, tmp_path: Path
) -> None:
    houses = HouseTasks()
    path = tmp_path / "one.json"
    write_habitat_episodes(path, generate_episodes([SCENE], seed=3, per_house=1, houses=houses), houses)
    raw = json.loads(path.read_text())["episodes"][0]
    given = read_habitat_episodes(path, houses)[0]  # what the file means, converted here
    r = client.post("/v1/habitat/episodes/convert", json={"episode": raw, "where": "one.json episode 0"})
    assert r.status_code == 200, r.text
    converted = ConvertedEpisode.model_validate(r.json())
    assert (converted.scene, converted.goal) == (given.scene, given.goal)
    start = converted.start_scene
    assert (start.x_m, start.y_m, start.yaw_rad) == (given.start.x_m, given.start.y_m, given.start.yaw_rad)
    moved = {**raw, "scene_id": "not a house"}
    bad = client.post("/v1/habitat/episodes/convert", json={"episode": moved, "where": "one.json episode 0"})
    _error(bad, 422, "GIBSON_EPISODE_INVALID")
    assert bad.json()["error"]["message"].startswith("one.json episode 0: scene_id")
    _error(client.post("/v1/habitat/episodes/convert", json={"where": "x"}), 422, "VALIDATION_ERROR")
