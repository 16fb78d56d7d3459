"""The simulator's REST API in-process, against a real Redis."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.contracts.common import GOAL_CATEGORIES
from objnav.contracts.sim import EpisodeMetrics, EpisodeStep
from objnav.store import Store
from objnav.testing import RedisServer
from services.sim.app import STATE_PART, create_app
from services.sim.core.procgen import plan_house
from services.sim.settings import SimSettings

SCENE = "procgen:3"


def _create(client: TestClient, goal: str = "bed", index: int = 0, **extra: object) -> EpisodeStep:
    r = client.post("/v1/episodes", json={"scene": SCENE, "goal": goal, "episode_index": index, **extra})
    assert r.status_code == 201, r.text
    return EpisodeStep.model_validate(r.json())


def _raw_state(store: Store, episode_id: str) -> dict[str, bytes]:
    return store.get_versioned(keys.episode(episode_id, STATE_PART)).fields


def _error(response: object, status: int, code: str) -> None:
    assert response.status_code == status, response.text  # type: ignore[attr-defined]
    assert response.json()["error"]["code"] == code  # type: ignore[attr-defined]


def test_readyz_reports_the_renderer(client: TestClient) -> None:
    body = client.get("/readyz").json()
    assert body["ready"] and body["info"]["renderer"] in ("egl", "tiny")


def test_create_stores_the_first_frame_with_its_meta(client: TestClient, store: Store) -> None:
    step = _create(client)
    assert step.step == 0 and step.pose.x_m == 0 and step.pose.heading_rad == 0 and not step.done
    assert step.frame_key == keys.frame(f"{step.episode_id}-s0000")
    frame = store.get_frame(step.frame_key, ["rgb", "depth", "semantic"])
    assert frame["rgb"].shape == (480, 640, 3) and frame["rgb"].dtype == np.uint8
    assert frame["depth"].dtype == np.float32 and frame["semantic"].dtype == np.int32
    meta = store.get_frame_meta(step.frame_key)
    assert meta["episode_id"] == step.episode_id and meta["step"] == 0
    assert meta["source"] == f"sim:{SCENE}" and meta["camera"]["hfov_deg"] == 79.0
    assert meta["pose"] == step.pose.model_dump()
    visible = {str(i) for i in np.unique(frame["semantic"]) if i != 0}
    assert set(meta["instance_categories"]) == visible


def test_same_scene_goal_index_gives_the_same_start_and_frame(client: TestClient, store: Store) -> None:
    a, b = _create(client, index=5), _create(client, index=5)
    fa = store.get_frame(a.frame_key, ["rgb"])["rgb"]
    fb = store.get_frame(b.frame_key, ["rgb"])["rgb"]
    np.testing.assert_array_equal(fa, fb)
    assert _metrics(client, a.episode_id).geodesic_start_m == _metrics(client, b.episode_id).geodesic_start_m


def _metrics(client: TestClient, episode_id: str) -> EpisodeMetrics:
    r = client.get(f"/v1/episodes/{episode_id}/metrics")
    assert r.status_code == 200, r.text
    return EpisodeMetrics.model_validate(r.json())


def test_actions_step_pose_and_frames(client: TestClient, store: Store) -> None:
    start = _create(client)
    eid = start.episode_id
    turned = EpisodeStep.model_validate(
        client.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left"}).json()
    )
    assert turned.step == 1 and turned.pose.heading_rad == pytest.approx(np.radians(30))
    assert turned.frame_key == keys.frame(f"{eid}-s0001") and store.exists(turned.frame_key)
    down = client.post(f"/v1/episodes/{eid}/actions", json={"action": "look_down"}).json()
    assert down["pose"]["tilt_rad"] == pytest.approx(-np.radians(30))
    moved = client.post(f"/v1/episodes/{eid}/actions", json={"action": "move_forward"}).json()
    travelled = np.hypot(moved["pose"]["x_m"], moved["pose"]["y_m"])
    assert travelled == pytest.approx(0.0 if moved["collided"] else 0.25)
    assert client.get(f"/v1/episodes/{eid}").json()["step"] == 3
    m = _metrics(client, eid)
    assert m.steps == 3 and not m.done and m.path_length_m == pytest.approx(travelled)
    assert 3.0 <= m.geodesic_start_m <= 30.0 + 0.1


def test_stop_ends_the_episode_and_later_actions_change_nothing(client: TestClient, store: Store) -> None:
    eid = _create(client).episode_id
    stopped = client.post(f"/v1/episodes/{eid}/actions", json={"action": "stop"}).json()
    assert stopped["done"] and stopped["step"] == 1
    before = _raw_state(store, eid)
    _error(client.post(f"/v1/episodes/{eid}/actions", json={"action": "move_forward"}), 409, "EPISODE_DONE")
    assert _raw_state(store, eid) == before
    assert not store.exists(keys.frame(f"{eid}-s0002"))
    m = _metrics(client, eid)
    assert m.done and m.stopped and m.success == (m.distance_to_goal_m < 0.1) and m.spl == 0.0


def test_bad_requests_are_typed_and_leave_state_unchanged(client: TestClient, store: Store) -> None:
    eid = _create(client).episode_id
    before = _raw_state(store, eid)
    _error(client.post(f"/v1/episodes/{eid}/actions", json={"action": "fly"}), 422, "VALIDATION_ERROR")
    _error(client.post(f"/v1/episodes/{eid}/actions", json={}), 422, "VALIDATION_ERROR")
    _error(client.post(f"/v1/episodes/{eid}/actions", content=b"move_forward"), 415, "UNSUPPORTED_MEDIA_TYPE")
    assert _raw_state(store, eid) == before
    for path in ("/v1/episodes/nope", "/v1/episodes/nope/metrics", "/v1/episodes/nope/topdown.png"):
        _error(client.get(path), 404, "UNKNOWN_EPISODE")
    _error(client.post("/v1/episodes/nope/actions", json={"action": "stop"}), 404, "UNKNOWN_EPISODE")
    _error(client.get("/v1/episodes/bad%20id/metrics"), 422, "VALIDATION_ERROR")


def test_bad_episode_parameters(client: TestClient) -> None:
    post = lambda **body: client.post("/v1/episodes", json={"scene": SCENE, "goal": "bed", **body})  # noqa: E731
    _error(post(scene="procgen:abc"), 422, "VALIDATION_ERROR")
    _error(post(scene="mars:1"), 422, "VALIDATION_ERROR")
    _error(post(scene="procgen:9999999999"), 404, "UNKNOWN_SCENE")
    _error(post(scene="file:nowhere"), 404, "UNKNOWN_SCENE")
    _error(post(goal="unicorn"), 422, "UNKNOWN_GOAL")
    _error(post(episode_index=-1), 422, "VALIDATION_ERROR")
    _error(post(episode_index=10**9), 422, "VALIDATION_ERROR")
    _error(post(episode_id="no spaces"), 422, "VALIDATION_ERROR")
    taken = _create(client, episode_id="fixed-id-1").episode_id
    _error(post(episode_id=taken), 409, "EPISODE_EXISTS")


def test_goal_absent_from_the_scene(client: TestClient) -> None:
    for seed in range(200):
        present = {p.category for p in plan_house(seed)[1]}
        missing = [g for g in GOAL_CATEGORIES if g not in present]
        if missing:
            break
    r = client.post("/v1/episodes", json={"scene": f"procgen:{seed}", "goal": missing[0]})
    _error(r, 422, "GOAL_NOT_IN_SCENE")
    info = client.get(f"/v1/scenes/procgen:{seed}").json()
    assert missing[0] not in info["goal_categories"]


def test_scene_info_and_topdown(client: TestClient) -> None:
    info = client.get(f"/v1/scenes/{SCENE}").json()
    assert info["kind"] == "procgen" and len(info["rooms"]) >= 5 and info["navigable_area_m2"] > 50
    assert sum(info["categories"].values()) == len(info["objects"])
    eid = _create(client).episode_id
    r = client.get(f"/v1/episodes/{eid}/topdown.png")
    assert r.headers["content-type"] == "image/png"
    image = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None and image.shape[0] > 100


def test_any_replica_continues_any_episode(client: TestClient, redis_server: RedisServer) -> None:
    eid = _create(client).episode_id
    client.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_right"})
    with TestClient(create_app(SimSettings(redis_url=redis_server.url))) as other:
        r = other.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_right"})
        assert r.status_code == 200 and r.json()["step"] == 2
        assert r.json()["pose"]["heading_rad"] == pytest.approx(-np.radians(60))
    assert client.post(f"/v1/episodes/{eid}/actions", json={"action": "stop"}).json()["step"] == 3


def test_redis_down_is_a_typed_503(redis_server: RedisServer) -> None:
    server = RedisServer()
    server.start()
    try:
        with TestClient(create_app(SimSettings(redis_url=server.url))) as c:
            eid = _create(c).episode_id
            server.kill()
            _error(
                c.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left"}), 503, "STORE_UNAVAILABLE"
            )
    finally:
        server.stop()


def test_a_failed_render_leaves_the_episode_as_it_was(
    client: TestClient, store: Store, redis_server: RedisServer
) -> None:
    eid = _create(client).episode_id
    before = _raw_state(store, eid)
    slow = SimSettings(redis_url=redis_server.url, render_timeout_s=1e-4)
    with TestClient(create_app(slow)) as impatient:
        _error(
            impatient.post(f"/v1/episodes/{eid}/actions", json={"action": "move_forward"}),
            503,
            "RENDER_TIMEOUT",
        )
    assert _raw_state(store, eid) == before
    r = client.post(f"/v1/episodes/{eid}/actions", json={"action": "turn_left"})
    assert r.status_code == 200 and r.json()["step"] == 1


def test_concurrent_actions_on_one_episode_lose_no_update(
    client: TestClient, store: Store, redis_server: RedisServer
) -> None:
    from concurrent.futures import ThreadPoolExecutor

    eid = _create(client).episode_id
    with TestClient(create_app(SimSettings(redis_url=redis_server.url))) as other:
        jobs = [(client, "turn_left"), (other, "turn_left"), (client, "look_down"), (other, "turn_left")] * 2

        def send(job: tuple[TestClient, str]) -> tuple[int, str]:
            r = job[0].post(f"/v1/episodes/{eid}/actions", json={"action": job[1]})
            return r.status_code, r.json().get("error", {}).get("code", "")

        with ThreadPoolExecutor(4) as pool:
            answers = list(pool.map(send, jobs))
    assert {status for status, _ in answers} <= {200, 409} and (200, "") in answers
    assert all(code == "EPISODE_BUSY" for status, code in answers if status == 409)
    final = client.get(f"/v1/episodes/{eid}").json()
    assert final["step"] == sum(status == 200 for status, _ in answers)  # no lost or doubled update
    # the stored frame of every step shows that step's state, not a concurrent loser's
    assert store.get_frame_meta(final["frame_key"])["pose"] == final["pose"]


def test_frames_can_expire_before_the_episode(redis_server: RedisServer, store: Store) -> None:
    settings = SimSettings(redis_url=redis_server.url, frame_ttl_s=120, episode_ttl_s=3600)
    with TestClient(create_app(settings)) as c:
        step = _create(c)
    frame_ttl = store.redis.ttl(step.frame_key)
    state_ttl = store.redis.ttl(keys.episode(step.episode_id, STATE_PART))
    assert 0 < frame_ttl <= 120 < state_ttl <= 3600
