"""POST /v1/score/descriptions on the app in-process (tiny random GPT-2, real Redis)."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import redis
from fastapi.testclient import TestClient

from objnav.contracts.common import GOAL_CATEGORIES
from services.scorer.cache import score_key
from services.scorer.settings import ScorerSettings

BEDROOM = {"id": "f1", "objects": ["lamp", "nightstand", "lamp"]}
KITCHEN = {"id": "f2", "objects": ["oven", "refrigerator", "sink"]}


def cache_keys(redis_url: str) -> list[bytes]:
    client = redis.Redis.from_url(redis_url)
    found = sorted(client.scan_iter("objnav:cache:score:*"))
    client.close()
    return found


def test_ready_reports_the_model(client: TestClient) -> None:
    ready = client.get("/readyz")
    assert ready.status_code == 200, ready.text
    info = ready.json()["info"]
    assert info["state"] == "ready" and info["source"] == "folder" and info["model"].endswith("@float32")


@pytest.mark.parametrize("mode", ["thesis", "label", "label-calibrated"])
def test_scores_each_frontier_over_the_default_labels(client: TestClient, mode: str) -> None:
    response = client.post(
        "/v1/score/descriptions", json={"goal": "bed", "mode": mode, "frontiers": [BEDROOM, KITCHEN]}
    )
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["mode"] == mode and body["labels"] == list(GOAL_CATEGORIES)
    assert [f["id"] for f in body["frontiers"]] == ["f1", "f2"]
    first = body["frontiers"][0]
    assert list(first["distribution"]) == list(GOAL_CATEGORIES)
    assert sum(first["distribution"].values()) == pytest.approx(1.0)
    assert first["goal_probability"] == first["distribution"]["bed"]
    assert first["sentences"][3] == "A room containing lamp, nightstand, and bed."
    assert first["description"]["objects"][0] == {
        "name": "lamp",
        "frames": 1,
        "detections": 2,
        "max_confidence": 1.0,
    }
    assert not first["empty"] and not first["cached"]
    # different contexts, different evidence
    assert first["distribution"] != body["frontiers"][1]["distribution"]


def test_empty_frontier_gets_the_uniform_score_flagged(client: TestClient) -> None:
    body = client.post(
        "/v1/score/descriptions", json={"goal": "tv", "frontiers": [{"id": "e", "objects": []}]}
    ).json()
    empty = body["frontiers"][0]
    assert empty["empty"] is True
    assert empty["goal_probability"] == pytest.approx(1 / 6)
    assert list(empty["distribution"].values()) == pytest.approx([1 / 6] * 6)


def test_second_request_is_answered_from_redis(client: TestClient, redis_url: str) -> None:
    request = {"goal": "bed", "mode": "label", "frontiers": [BEDROOM]}
    first = client.post("/v1/score/descriptions", json=request).json()["frontiers"][0]
    model = client.get("/readyz").json()["info"]["model"]
    key = score_key(model, "label", "A room containing lamp, nightstand, and", GOAL_CATEGORIES)
    assert cache_keys(redis_url) == [key.encode()]
    again = client.post("/v1/score/descriptions", json=request).json()["frontiers"][0]
    assert again["cached"] is True
    assert again["distribution"] == pytest.approx(first["distribution"])
    # another mode is another entry
    client.post("/v1/score/descriptions", json={**request, "mode": "thesis"})
    assert len(cache_keys(redis_url)) == 2


def test_custom_labels_and_goal_outside_the_categories(client: TestClient) -> None:
    custom = client.post(
        "/v1/score/descriptions",
        json={"goal": "sink", "labels": ["sink", "oven"], "frontiers": [KITCHEN]},
    ).json()
    assert custom["labels"] == ["sink", "oven"]
    assert list(custom["frontiers"][0]["distribution"]) == ["sink", "oven"]
    appended = client.post("/v1/score/descriptions", json={"goal": "Wardrobe", "frontiers": [BEDROOM]}).json()
    assert appended["labels"] == [*GOAL_CATEGORIES, "wardrobe"] and appended["goal"] == "wardrobe"


def test_the_description_cap_keeps_the_most_frequent(
    make_client: Callable[[ScorerSettings], TestClient], scorer_settings: ScorerSettings
) -> None:
    client = make_client(scorer_settings.model_copy(update={"max_description_objects": 2}))
    body = client.post(
        "/v1/score/descriptions",
        json={
            "goal": "bed",
            "frontiers": [{"id": "a", "objects": ["vase", "book", "clock", "book", "clock"]}],
        },
    ).json()
    description = body["frontiers"][0]["description"]
    assert [o["name"] for o in description["objects"]] == ["book", "clock"]
    assert description["dropped"] == ["vase"]


def test_scores_without_redis_are_not_cached_but_served(
    make_client: Callable[[ScorerSettings], TestClient], scorer_settings: ScorerSettings
) -> None:
    from objnav.testing import free_port

    down = scorer_settings.model_copy(update={"redis_url": f"redis://127.0.0.1:{free_port()}/0"})
    client = make_client(down)
    assert client.get("/readyz").status_code == 503  # Redis is reported down ...
    response = client.post("/v1/score/descriptions", json={"goal": "bed", "frontiers": [BEDROOM]})
    assert response.status_code == 200, response.text  # ... and scoring still works
    assert response.json()["frontiers"][0]["cached"] is False
