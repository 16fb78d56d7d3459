"""The viewer's routes (the orchestrator app in process, a real Redis; the mapper is not running):
pages and assets need nothing from outside, data routes answer typed JSON errors, the event
stream ends with the episode, and the pictures are PNGs even without a map."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav import keys
from objnav.contracts.common import Camera, Pose
from objnav.contracts.orchestrator import EpisodeSpec
from objnav.contracts.sim import EpisodeStep
from objnav.store import Store
from objnav.testing import free_port
from services.orchestrator.agent import LoopState, Trajectory
from services.orchestrator.app import create_app
from services.orchestrator.outputs import LIVE_PART, TRAJECTORY_PART, live_state
from services.orchestrator.settings import OrchestratorSettings

EPISODE = "ep-viewer-test"
DECISION = {
    "step": 0,
    "rule": "score>high",
    "chosen": "r470c480",
    "frontiers": [
        {
            "id": "r470c480",
            "rank": 0,
            "utility": 30,
            "distance_m": 1.0,
            "objects": ["bed"],
            "score": 0.8,
            "context": "A room containing bed",
        },
        {
            "id": "r490c470",
            "rank": 1,
            "utility": 20,
            "distance_m": 2.0,
            "objects": [],
            "score": None,
            "context": None,
        },
    ],
}


@pytest.fixture
def client(redis_url: str) -> Iterator[TestClient]:
    dead = f"http://127.0.0.1:{free_port()}"
    settings = OrchestratorSettings(redis_url=redis_url, mapper_url=dead, request_timeout_s=1.0)
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        yield c


def _publish(store: Store, done: bool) -> str:
    rgb = np.zeros((48, 64, 3), np.uint8)
    frame_key = store.put_frame(f"{EPISODE}-0", {"rgb": rgb, "depth": np.ones((48, 64), np.float32)})
    step = EpisodeStep(
        episode_id=EPISODE,
        scene="procgen:1",
        goal="bed",
        step=3,
        pose=Pose(x_m=0.5, y_m=0.0, heading_rad=0.0),
        frame_key=frame_key,
        camera=Camera(width_px=64, height_px=48),
    )
    state = LoopState(EpisodeSpec(scene="procgen:1", goal="bed"), EPISODE, step, np.random.default_rng(0))
    trajectory = Trajectory(
        poses=[{"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}, step.pose.model_dump()],
        actions=["move_forward"],
        collided=[False, False],
        frame_keys=[frame_key, frame_key],
        goals=[{"kind": "frontier", "cells": [[470, 480]]}],
        decisions=[DECISION],
        detections={
            frame_key: [
                {
                    "category": "bed",
                    "confidence": 0.9,
                    "box_xyxy_px": [2, 2, 30, 30],
                    "source": "ground-truth",
                    "instance_id": 4,
                }
            ]
        },
    )
    store.put_json(keys.episode(EPISODE, LIVE_PART), live_state(state, trajectory, done=done))
    store.put_json(keys.episode(EPISODE, TRAJECTORY_PART), trajectory.to_json())
    return frame_key


def _png_shape(body: bytes) -> tuple[int, ...]:
    image = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    return tuple(image.shape)


def test_pages_and_assets_load_nothing_from_outside(client: TestClient) -> None:
    for path in ("/viewer", f"/viewer/episodes/{EPISODE}", "/viewer/runs/run-1"):
        page = client.get(path)
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        assert "/viewer/static/viewer.js" in page.text
        assert not re.search(r"(src|href)=\"(https?:)?//", page.text), path
    script = client.get("/viewer/static/viewer.js")
    assert script.status_code == 200 and "EventSource" in script.text
    assert "http://" not in script.text and "https://" not in script.text
    missing = client.get("/viewer/static/app.py")
    assert missing.status_code == 404 and missing.json()["error"]["code"] == "NOT_FOUND"


def test_unknown_episodes_and_bad_steps_are_typed_json(client: TestClient, store: Store) -> None:
    for path in ("live", "trajectory", "frame.png", "map.png"):
        r = client.get(f"/viewer/episodes/nope/{path}")
        assert r.status_code == 404 and r.json()["error"]["code"] == "EPISODE_NOT_FOUND", path
    assert client.get("/viewer/runs/nope/episodes").json()["error"]["code"] == "RUN_NOT_FOUND"
    assert client.get("/viewer/episodes/bad id!").json()["error"]["code"] == "VALIDATION_ERROR"
    _publish(store, done=True)
    outside = client.get(f"/viewer/episodes/{EPISODE}/frame.png", params={"step": 7})
    assert outside.status_code == 422 and "outside the recording" in outside.json()["error"]["message"]
    assert client.get(f"/viewer/episodes/{EPISODE}/map.png", params={"step": -1}).status_code == 422


def test_pictures_of_the_live_and_the_recorded_steps(client: TestClient, store: Store) -> None:
    _publish(store, done=False)
    frame = client.get(f"/viewer/episodes/{EPISODE}/frame.png")
    assert frame.status_code == 200 and _png_shape(frame.content) == (48, 64, 3)
    for params in ({}, {"step": 0}, {"step": 1}):  # no mapper: the path and frontiers alone
        picture = client.get(f"/viewer/episodes/{EPISODE}/map.png", params=params)
        assert picture.status_code == 200 and picture.headers["content-type"] == "image/png"
        assert _png_shape(picture.content)[0] > 40
    listed = client.get("/viewer/api/episodes").json()
    assert [e["episode_id"] for e in listed] == [EPISODE] and listed[0]["done"] is False


def test_the_event_stream_sends_the_state_and_ends_with_the_episode(client: TestClient, store: Store) -> None:
    _publish(store, done=True)
    with client.stream("GET", f"/viewer/episodes/{EPISODE}/events") as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        text = "".join(stream.iter_text())
    data = [json.loads(line[6:]) for line in text.splitlines() if line.startswith("data: ")]
    data = [d for d in data if "step" in d]
    assert data and data[0]["step"] == 3 and data[0]["decision"]["chosen"] == "r470c480"
    assert data[0]["path_xy_m"] == [[0.0, 0.0], [0.5, 0.0]]
    assert "event: end" in text
