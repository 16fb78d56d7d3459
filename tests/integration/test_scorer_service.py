"""The scorer as a real uvicorn process with SmolLM2-135M (the cached conversion), a real
ground-truth detector process and a real redis-server.

The first run on a machine converts the packaged GGUF once (about 20 s); later runs load
the cached copy under ~/.cache/objnav/models.
"""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import numpy as np
import pytest

from objnav.clients.scorer import ScorerClient
from objnav.contracts.scorer import (
    FrontierFrames,
    FrontierObjects,
    ScoreDescriptionsRequest,
    ScoreFrontiersRequest,
)
from objnav.errors import ObjnavError
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.scorer.models import Models
from services.scorer.settings import ScorerSettings

pytestmark = [pytest.mark.integration, pytest.mark.slow]
READY_TIMEOUT_S = 180.0
CATEGORIES = {"1": "toilet", "2": "sink", "3": "bed", "4": "couch", "5": "tv"}


@pytest.fixture(scope="module")
def stack(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[tuple[RedisServer, ServiceProcess, ServiceProcess]]:
    logs = tmp_path_factory.mktemp("scorer-logs")
    redis = RedisServer()
    redis.start()
    detector_port = free_port()
    detector = ServiceProcess(
        "detector",
        {"OBJNAV_DETECTOR_REDIS_URL": redis.url, "OBJNAV_DETECTOR_BACKEND": "ground-truth"},
        detector_port,
        logs,
    )
    scorer = ServiceProcess(
        "scorer",
        {
            "OBJNAV_SCORER_REDIS_URL": redis.url,
            "OBJNAV_SCORER_DETECTOR_URL": detector.url,
            "OBJNAV_SCORER_DETECTOR_TIMEOUT_S": "5",
            "OBJNAV_SCORER_EMBEDDING_MODEL": "",
            # float32 weights: the pair compared below (P(toilet) 0.28 for "toilet, sink" against 0.25
            # for "couch, tv" in float32) flips on int8-weights (0.23 / 0.26), whose ranking holds only
            # on average (benchmarks/README.md, "Second pass")
            "OBJNAV_SCORER_ONNX_PRECISION": "float32",
        },
        free_port(),
        logs,
    )
    try:
        for proc in (detector, scorer):
            proc.wait_responding(READY_TIMEOUT_S)
            wait_until(
                lambda p=proc: httpx.get(f"{p.url}/readyz", timeout=5).status_code == 200,
                READY_TIMEOUT_S,
                f"{proc.name} ready",
                poll_s=0.5,
            )
        yield redis, detector, scorer
    finally:
        scorer.stop()
        detector.stop()
        redis.stop()


@pytest.fixture
def store(stack: tuple[RedisServer, ServiceProcess, ServiceProcess]) -> Iterator[Store]:
    client = connect(stack[0].url)
    yield Store(client, ttl_s=600)
    client.close()


def put_frame(store: Store, frame_id: str, instances: list[int]) -> str:
    semantic = np.zeros((48, 64), np.int32)
    for i, instance in enumerate(instances):
        semantic[4 + 8 * i : 10 + 8 * i, 5:40] = instance
    return store.put_frame(
        frame_id,
        {"rgb": np.full((48, 64, 3), 90, np.uint8), "semantic": semantic},
        {"episode_id": "it", "step": 0, "instance_categories": CATEGORIES},
    )


def test_frontiers_scored_by_smollm2(
    stack: tuple[RedisServer, ServiceProcess, ServiceProcess], store: Store
) -> None:
    _, _, scorer = stack
    put_frame(store, "it-1", [1, 2])  # toilet, sink
    put_frame(store, "it-2", [4, 5])  # couch, tv
    with httpx.Client(base_url=scorer.url, timeout=30) as http:
        client = ScorerClient(http)
        info = client.readiness()["info"]
        # the defaults resolved on this machine: onnx on a CPU (then float32, set above), torch on a GPU
        expected = Models(ScorerSettings(onnx_precision="float32"))
        assert info["model"] == expected.model_id == f"smollm2-135m-instruct@{expected.dtype}"
        assert info["state"] == "ready" and info["runtime"] == str(expected.runtime)
        request = ScoreFrontiersRequest(
            goal="toilet",
            mode="label",
            frontiers=[
                FrontierFrames(id="bath", frame_keys=["it-1"]),
                FrontierFrames(id="lounge", frame_keys=["it-2"]),
            ],
        )
        bath, lounge = client.score_frontiers(request).frontiers
        assert bath.description.context == "A room containing toilet, sink, and"
        assert bath.goal_probability > lounge.goal_probability
        again = client.score_frontiers(request).frontiers[0]
        assert again.cached and again.goal_probability == pytest.approx(bath.goal_probability)
        words = ScoreDescriptionsRequest(
            goal="bed",
            mode="label",
            frontiers=[FrontierObjects(id="b", objects=["nightstand", "wardrobe", "lamp"])],
        )
        bedroom = client.score_descriptions(words).frontiers[0]
        assert max(bedroom.distribution, key=bedroom.distribution.__getitem__) == "bed"


def test_detector_down_is_a_typed_503(
    stack: tuple[RedisServer, ServiceProcess, ServiceProcess], store: Store
) -> None:
    _, detector, scorer = stack
    put_frame(store, "it-9", [3])
    detector.stop()
    with httpx.Client(base_url=scorer.url, timeout=30) as http:
        with pytest.raises(ObjnavError) as failure:
            ScorerClient(http).score_frontiers(
                ScoreFrontiersRequest(goal="bed", frontiers=[FrontierFrames(id="a", frame_keys=["it-9"])])
            )
        assert failure.value.code == "UPSTREAM_UNAVAILABLE"
        assert "detector" in failure.value.message
        assert httpx.get(f"{scorer.url}/readyz", timeout=5).status_code == 200  # scoring words still works
