"""The mapper app in-process over the real Redis of tests/conftest.py, and frame helpers."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from objnav.contracts.common import Camera, Pose
from objnav.store import Store
from services.mapper.app import create_app
from services.mapper.settings import MapperSettings

PutFrame = Callable[..., str]
DEFAULT_CAMERA = Camera()


@pytest.fixture
def settings(redis_url: str) -> MapperSettings:
    return MapperSettings(redis_url=redis_url, episode_ttl_s=600)


@pytest.fixture
def client(settings: MapperSettings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def put_frame(store: Store) -> PutFrame:
    """Store a frame as a frame source would: depth (+ rgb), meta with pose and camera."""

    def put(
        frame_id: str,
        depth: np.ndarray,
        pose: Pose | None = None,
        camera: Camera | None = DEFAULT_CAMERA,
        episode_id: str = "ep1",
    ) -> str:
        meta: dict[str, object] = {"episode_id": episode_id}
        if pose is not None:
            meta["pose"] = pose.model_dump()
        if camera is not None:
            meta["camera"] = camera.model_dump()
        rgb = np.zeros((*depth.shape[:2], 3), np.uint8) if depth.ndim >= 2 else np.zeros((1, 1, 3), np.uint8)
        return store.put_frame(frame_id, {"depth": depth, "rgb": rgb}, meta)

    return put
