"""The mapper through its REST API with a real Redis: map, frontiers, objects, bad input."""

from __future__ import annotations

import math
import threading

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.clients.mapper import MapperClient
from objnav.contracts.common import Camera, Detection, Pose
from objnav.contracts.mapper import FrontiersResponse, ObjectsResponse, ObservationResponse
from objnav.encoding import ARRAY_MEDIA_TYPE, decode_array
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.store import Store
from services.mapper.app import create_app
from services.mapper.settings import MapperSettings
from tests.service.mapper.conftest import PutFrame
from tests.unit.mapper.scenes import box_room, floor_depth, room_depth, wall_depth

CAMERA = Camera()
EAST = Pose(x_m=0.0, y_m=0.0, heading_rad=0.0)
# a 6 m room with a 1 m doorway in its east wall, and a wall 1.5 m beyond it
DOOR_ROOM = [*box_room(3.0, [("east", -0.5, 0.5)]), ((4.5, -3.0), (4.5, 3.0))]


def integrate(client: TestClient, episode: str, frame_key: str, pose: Pose, **extra: object) -> dict:
    body = {"frame_key": frame_key, "pose": pose.model_dump(), **extra}
    response = client.post(f"/v1/episodes/{episode}/observations", json=body)
    assert response.status_code == 200, response.text
    return dict(response.json())


def stored_map(store: Store, episode: str) -> tuple[int, dict[str, bytes]]:
    current = store.get_versioned(keys.episode(episode, MAP_PART))
    return current.version, current.fields


def test_observation_writes_the_map_the_planner_reads(
    client: TestClient, put_frame: PutFrame, store: Store
) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    body = ObservationResponse.model_validate(integrate(client, "ep1", key, EAST))
    assert body.observation_index == 0 and body.map_version == 1 and body.agent_cell == (480, 480)
    assert body.new_obstacle_cells > 50 and body.invalid_depth_px == 0
    version, fields = stored_map(store, "ep1")
    layout = LayoutMap.from_fields(fields)  # exactly what the planner decodes
    assert version == 1
    assert set(np.nonzero(layout.obstacle)[1].tolist()) == {520}
    assert layout.explored[480, 490] and not layout.collision.any()
    ttl = store.redis.ttl(keys.episode("ep1", MAP_PART))
    assert 0 < ttl <= 600
    assert 0 < store.redis.ttl(keys.episode("ep1", "observations")) <= 600


def test_map_route_returns_three_uint8_channels(client: TestClient, put_frame: PutFrame) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    integrate(client, "ep1", key, EAST, collided=True)
    response = client.get("/v1/episodes/ep1/map")
    assert response.status_code == 200
    assert response.headers["content-type"] == ARRAY_MEDIA_TYPE
    assert response.headers["x-map-version"] == "1"
    stacked = decode_array(response.content)
    assert stacked.shape == (3, 960, 960) and stacked.dtype == np.uint8
    assert stacked[0, :, 520].any() and stacked[1, 480, 490] == 1 and stacked[2].any()


def test_map_png_is_a_picture_of_the_local_window(client: TestClient, put_frame: PutFrame) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    integrate(client, "ep1", key, EAST)
    response = client.get("/v1/episodes/ep1/map.png")
    assert response.status_code == 200 and response.headers["content-type"] == "image/png"
    image = cv2.imdecode(np.frombuffer(response.content, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (480, 480, 3)
    full = client.get("/v1/episodes/ep1/map.png", params={"full": "true", "scale": 2})
    assert cv2.imdecode(np.frombuffer(full.content, np.uint8), cv2.IMREAD_COLOR).shape == (1920, 1920, 3)


def turn_in_place(client: TestClient, put_frame: PutFrame, episode: str, walls: list) -> list[str]:
    frame_keys = []
    for k in range(12):
        pose = Pose(x_m=0.0, y_m=0.0, heading_rad=k * math.pi / 6)
        key = put_frame(f"{episode}-f{k}", room_depth(CAMERA, 0.0, 0.0, pose.heading_rad, walls), pose)
        integrate(client, episode, key, pose)
        frame_keys.append(key)
    return frame_keys


def test_a_turn_in_a_room_finds_frontiers_at_the_doorway_with_the_frames_that_saw_it(
    client: TestClient, put_frame: PutFrame
) -> None:
    frame_keys = turn_in_place(client, put_frame, "ep1", DOOR_ROOM)
    response = client.get("/v1/episodes/ep1/frontiers")
    assert response.status_code == 200
    body = FrontiersResponse.model_validate(response.json())
    assert body.observations == 12 and body.agent_cell == (480, 480)
    assert body.frontiers, "the doorway must give a frontier"
    facing_door = {frame_keys[0], frame_keys[1], frame_keys[11]}
    for frontier in body.frontiers:
        assert 3.0 <= frontier.x_m <= 4.6 and abs(frontier.y_m) <= 1.0  # beyond the doorway
        assert 0.5 < frontier.distance_m < 5.0
        assert frontier.observation_keys and set(frontier.observation_keys) <= facing_door
        assert frontier.observation_indices == sorted(frontier.observation_indices)
        assert frontier.size_cells == len(frontier.cells) > 4
    closed = [*box_room(3.0, [])]
    turn_in_place(client, put_frame, "closed", closed)
    assert client.get("/v1/episodes/closed/frontiers").json()["frontiers"] == []


def test_detections_localise_objects_nearest_first(client: TestClient, put_frame: PutFrame) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    integrate(client, "ep1", key, EAST)
    bed = Detection(category="bed", confidence=0.95, box_xyxy_px=(300, 100, 340, 200), source="test")
    body = {"frame_key": key, "detections": [bed.model_dump()]}
    response = client.post("/v1/episodes/ep1/detections", json=body)
    assert response.status_code == 200, response.text
    assert response.json()["cells_added"]["bed"] > 0
    objects = ObjectsResponse.model_validate(client.get("/v1/episodes/ep1/objects").json())
    nearest = objects.nearest("bed")
    assert nearest is not None and nearest.nearest_cell[1] == 520 and nearest.frame_keys == [key]
    assert abs(nearest.distance_m - 2.0) < 0.1
    only_tv = client.get("/v1/episodes/ep1/objects", params={"category": "tv"}).json()
    assert only_tv["instances"] == {"tv": []}
    assert nearest.outline is None  # outlines only for the category asked for
    outlined = client.get("/v1/episodes/ep1/objects", params={"outline_of": "bed"}).json()
    outline = outlined["instances"]["bed"][0]["outline"]
    assert list(nearest.nearest_cell) in outline and 0 < len(outline) <= nearest.cells
    too_long = client.get("/v1/episodes/ep1/objects", params={"outline_of": "x" * 65})
    assert too_long.status_code == 422 and too_long.json()["error"]["code"] == "VALIDATION_ERROR"
    [landed] = response.json()["localised"]
    assert landed["category"] == "bed" and abs(landed["nearest_range_m"] - 2.0) < 0.1
    assert landed["confidence"] == 0.95  # the verified stop ranges with the most confident detection


def test_a_forgotten_instance_is_gone_and_a_missing_one_is_a_404(
    client: TestClient, put_frame: PutFrame
) -> None:
    key = put_frame("f0", wall_depth(CAMERA, 2.0), EAST)
    integrate(client, "ep1", key, EAST)
    bed = Detection(category="bed", confidence=0.95, box_xyxy_px=(300, 100, 340, 200), source="test")
    client.post("/v1/episodes/ep1/detections", json={"frame_key": key, "detections": [bed.model_dump()]})
    cell = ObjectsResponse.model_validate(client.get("/v1/episodes/ep1/objects").json()).instances["bed"][0]
    missing = client.post("/v1/episodes/ep1/objects/forget", json={"category": "bed", "cell": [10, 10]})
    assert missing.status_code == 404 and missing.json()["error"]["code"] == "INSTANCE_NOT_FOUND"
    other = client.post("/v1/episodes/ep1/objects/forget", json={"category": "tv", "cell": cell.nearest_cell})
    assert other.status_code == 404 and other.json()["error"]["code"] == "INSTANCE_NOT_FOUND"
    assert client.get("/v1/episodes/ep1/objects").json()["instances"]["bed"]  # nothing removed
    gone = client.post("/v1/episodes/ep1/objects/forget", json={"category": "bed", "cell": cell.nearest_cell})
    assert gone.status_code == 200 and gone.json()["cells_removed"] == cell.cells
    assert client.get("/v1/episodes/ep1/objects").json()["instances"]["bed"] == []
    bad = client.post("/v1/episodes/ep1/objects/forget", json={"category": "bed", "cell": [-1, 3]})
    assert bad.status_code == 422
    unknown = client.post("/v1/episodes/nope/objects/forget", json={"category": "bed", "cell": [1, 3]})
    assert unknown.status_code == 404 and unknown.json()["error"]["code"] == "EPISODE_NOT_FOUND"


def test_two_replicas_writing_one_episode_lose_no_update(
    settings: MapperSettings, put_frame: PutFrame, store: Store
) -> None:
    floor = floor_depth(CAMERA)
    poses = [Pose(x_m=0.0, y_m=0.0, heading_rad=k * 2 * math.pi / 16) for k in range(16)]
    frame_keys = [put_frame(f"c{k}", floor, pose) for k, pose in enumerate(poses)]
    errors: list[str] = []
    with TestClient(create_app(settings)) as a, TestClient(create_app(settings)) as b:

        def run(replica: TestClient, indices: range) -> None:
            for k in indices:
                body = {"frame_key": frame_keys[k], "pose": poses[k].model_dump()}
                response = replica.post("/v1/episodes/race/observations", json=body)
                if response.status_code != 200:
                    errors.append(response.text)

        threads = [
            threading.Thread(target=run, args=(a, range(0, 16, 2))),
            threading.Thread(target=run, args=(b, range(1, 16, 2))),
        ]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert errors == []
    version, fields = stored_map(store, "race")
    layout = LayoutMap.from_fields(fields)
    assert version == 16 and layout.meta["observations"] == 16
    records = store.redis.lrange(keys.episode("race", "observations"), 0, -1)
    assert len(records) == 16
    # every heading's floor is in the map: cells 3 m away in all 16 directions
    for pose in poses:
        row, col = (
            480 - round(3 * math.sin(pose.heading_rad) / 0.05),
            480 + round(3 * math.cos(pose.heading_rad) / 0.05),
        )
        assert layout.explored[row, col]


def test_a_replica_never_serves_its_decoded_map_after_another_replica_wrote(
    settings: MapperSettings, put_frame: PutFrame
) -> None:
    # Each replica keeps the map it decoded last; a write elsewhere must make it read Redis again.
    west = Pose(x_m=0.0, y_m=0.0, heading_rad=math.pi)
    east_key = put_frame("e0", wall_depth(CAMERA, 2.0), EAST)
    west_key = put_frame("w0", wall_depth(CAMERA, 2.0), west)
    with TestClient(create_app(settings)) as a, TestClient(create_app(settings)) as b:
        integrate(a, "two", east_key, EAST)
        first = a.get("/v1/episodes/two/map")  # a now holds version 1 decoded
        assert first.headers["x-map-version"] == "1"
        integrate(b, "two", west_key, west)
        second = a.get("/v1/episodes/two/map")
        assert second.headers["x-map-version"] == "2"
        obstacle = decode_array(second.content)[0]
        assert obstacle[:, 520].any() and obstacle[:, 440].any()  # both walls, 2 m east and west
        # a's next observation builds on b's map, not on its own older copy
        body = ObservationResponse.model_validate(integrate(a, "two", east_key, EAST))
        assert body.map_version == 3
        assert decode_array(b.get("/v1/episodes/two/map").content)[0][:, 440].any()


def test_http_client_and_in_process_client_agree(
    client: TestClient, put_frame: PutFrame, store: Store
) -> None:
    from services.mapper.local import LocalMapper

    http = MapperClient(client)
    local = LocalMapper(store)
    for k in range(12):
        pose = Pose(x_m=0.0, y_m=0.0, heading_rad=k * math.pi / 6)
        key = put_frame(f"g{k}", room_depth(CAMERA, 0.0, 0.0, pose.heading_rad, DOOR_ROOM), pose)
        assert http.integrate("ep1", key, pose) == local.integrate("ep1", key, pose)
    assert http.frontiers("ep1") == local.frontiers("ep1")
    assert (http.map_array("ep1") == local.map_array("ep1")).all()
    tv = Detection(category="tv", confidence=0.9, box_xyxy_px=(300, 150, 340, 200), source="test")
    assert http.add_detections("ep1", "g0", [tv]) == local.add_detections("ep1", "g0", [tv])
    assert http.objects("ep1") == local.objects("ep1")
    assert http.nearest_object("ep1", "tv") == local.nearest_object("ep1", "tv") is not None
    cell = local.objects("ep1").instances["tv"][0].nearest_cell
    assert http.forget_object("ep1", "tv", cell) == local.forget_object("ep1", "tv", cell)
    assert http.objects("ep1") == local.objects("ep1") and http.objects("ep1").instances["tv"] == []
    assert http.layout_map("ep1").obstacle.sum() == local.layout_map("ep1").obstacle.sum()
    http.delete_episode("ep1")
    assert client.get("/v1/episodes/ep1/frontiers").status_code == 404


@pytest.mark.parametrize("route", ["frontiers", "objects", "map", "map.png"])
def test_unknown_episode_is_a_typed_404(client: TestClient, route: str) -> None:
    response = client.get(f"/v1/episodes/nobody/{route}")
    assert response.status_code == 404
    assert response.json()["error"]["code"] == "EPISODE_NOT_FOUND"


def test_a_deleted_and_restarted_episode_uses_only_its_new_observations(
    client: TestClient, put_frame: PutFrame
) -> None:
    first = turn_in_place(client, put_frame, "again", DOOR_ROOM)
    assert client.get("/v1/episodes/again/frontiers").json()["observations"] == 12
    assert client.delete("/v1/episodes/again").status_code == 204
    assert client.get("/v1/episodes/again/frontiers").status_code == 404
    second = turn_in_place(client, put_frame, "again2", DOOR_ROOM)  # same scene, other frame keys
    del second
    keys_again = []
    for k in range(3):  # restart "again" with 3 new frames facing the door
        pose = Pose(x_m=0.0, y_m=0.0, heading_rad=(k - 1) * math.pi / 6)
        key = put_frame(f"again-new{k}", room_depth(CAMERA, 0.0, 0.0, pose.heading_rad, DOOR_ROOM), pose)
        integrate(client, "again", key, pose)
        keys_again.append(key)
    body = client.get("/v1/episodes/again/frontiers").json()
    assert body["observations"] == 3
    attached = {k for f in body["frontiers"] for k in f["observation_keys"]}
    assert attached and attached <= set(keys_again) and not attached & set(first)


def test_detections_use_the_frame_meta_pose_when_the_frame_was_not_integrated(
    client: TestClient, put_frame: PutFrame
) -> None:
    integrate(client, "ep1", put_frame("f0", wall_depth(CAMERA, 2.0), EAST), EAST)
    north = Pose(x_m=0.0, y_m=0.0, heading_rad=math.pi / 2)
    key = put_frame("side", wall_depth(CAMERA, 2.0), north)  # detector saw it, mapper did not
    chair = Detection(category="chair", confidence=0.92, box_xyxy_px=(300, 100, 340, 200), source="test")
    response = client.post(
        "/v1/episodes/ep1/detections", json={"frame_key": key, "detections": [chair.model_dump()]}
    )
    assert response.status_code == 200, response.text
    nearest = ObjectsResponse.model_validate(client.get("/v1/episodes/ep1/objects").json()).nearest("chair")
    assert nearest is not None and nearest.nearest_cell[0] == 480 - 40  # 2 m north
