"""Bad input gives a typed 4xx (code + message) and leaves Redis unchanged."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import redis
from fastapi.testclient import TestClient

from services.scorer.settings import ScorerSettings
from tests.service.scorer.conftest import FakeDetectorTransport

PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 64
OK = {"id": "a", "objects": ["sink"]}


def dbsize(redis_url: str) -> int:
    client = redis.Redis.from_url(redis_url)
    size = int(client.dbsize())  # type: ignore[arg-type]
    client.close()
    return size


def assert_error(response: Any, status: int, code: str) -> None:
    assert response.status_code == status, response.text
    error = response.json()["error"]
    assert error["code"] == code and error["message"]


@pytest.mark.parametrize(
    ("body", "status", "code"),
    [
        ({"goal": "bed", "mode": "vibes", "frontiers": [OK]}, 422, "UNKNOWN_MODE"),
        ({"goal": "bed", "model": "gpt2-xl", "frontiers": [OK]}, 422, "UNKNOWN_MODEL"),
        ({"goal": "bed", "labels": [], "frontiers": [OK]}, 422, "EMPTY_LABELS"),
        (
            {"goal": "bed", "labels": [f"l{i}" for i in range(9)] + ["bed"], "frontiers": [OK]},
            422,
            "TOO_MANY_LABELS",
        ),
        ({"goal": "bed", "labels": ["bed", "x" * 49], "frontiers": [OK]}, 422, "BAD_WORD"),
        ({"goal": "bed", "labels": ["bed", "bed"], "frontiers": [OK]}, 422, "BAD_WORD"),
        ({"goal": "bed", "frontiers": [{"id": "a", "objects": ["sink, and bed"]}]}, 422, "BAD_WORD"),
        ({"goal": "bed", "labels": ["chair", "tv"], "frontiers": [OK]}, 422, "GOAL_NOT_IN_LABELS"),
        ({"goal": "bed", "frontiers": []}, 422, "NO_FRONTIERS"),
        (
            {"goal": "bed", "frontiers": [{"id": str(i), "objects": []} for i in range(5)]},
            422,
            "TOO_MANY_FRONTIERS",
        ),
        ({"goal": "bed", "frontiers": [{"id": "a", "objects": ["cup"] * 17}]}, 422, "TOO_MANY_OBJECTS"),
        ({"goal": "bed", "frontiers": [{"id": "a", "objects": ["   "]}]}, 422, "BAD_WORD"),
        ({"goal": "bed", "frontiers": [OK, OK]}, 422, "DUPLICATE_ID"),
        ({"goal": "", "frontiers": [OK]}, 422, "VALIDATION_ERROR"),
        ({"frontiers": [OK]}, 422, "VALIDATION_ERROR"),
    ],
)
def test_bad_descriptions_request(
    client: TestClient, redis_url: str, body: dict[str, Any], status: int, code: str
) -> None:
    before = dbsize(redis_url)
    assert_error(client.post("/v1/score/descriptions", json=body), status, code)
    assert dbsize(redis_url) == before


def test_not_json_is_415(client: TestClient) -> None:
    response = client.post(
        "/v1/score/descriptions", content=b"goal=bed", headers={"content-type": "text/plain"}
    )
    assert_error(response, 415, "UNSUPPORTED_MEDIA_TYPE")


@pytest.mark.parametrize(
    ("files", "data", "status", "code"),
    [
        ([("g", ("notes.txt", b"hello, not an image", "image/png"))], {"goal": "bed"}, 415, "NOT_AN_IMAGE"),
        ([("g", ("empty.png", b"", "image/png"))], {"goal": "bed"}, 415, "NOT_AN_IMAGE"),
        ([("g", ("big.png", PNG + b"\x00" * 5000, "image/png"))], {"goal": "bed"}, 413, "FILE_TOO_LARGE"),
        ([("g", (f"{i}.png", PNG, "image/png")) for i in range(4)], {"goal": "bed"}, 413, "TOO_MANY_FILES"),
        ([("g", ("a.png", PNG, "image/png"))], {"goal": "bed", "mode": "nope"}, 422, "UNKNOWN_MODE"),
        ([("g", ("a.png", PNG, "image/png"))], {}, 400, "BAD_UPLOAD"),
        ([("goal", ("a.png", PNG, "image/png"))], {"mode": "label"}, 400, "BAD_UPLOAD"),
        ([], {"goal": "bed"}, 422, "NO_FRONTIERS"),
        ([], {"goal": "bed", "g": ["k1", "k2", "k3", "k4", "k5"]}, 422, "TOO_MANY_FRAMES"),
        ([], {"goal": "bed", "g": "bad key!"}, 422, "VALIDATION_ERROR"),
    ],
)
def test_bad_upload(
    client: TestClient,
    fake_detector: FakeDetectorTransport,
    redis_url: str,
    files: list[Any],
    data: dict[str, Any],
    status: int,
    code: str,
) -> None:
    before = dbsize(redis_url)
    if files:
        response = client.post("/v1/score/frames", data=data, files=files)
    else:  # text fields only, still multipart: parts without a file name
        parts = [(k, (None, v)) for k, vs in data.items() for v in ([vs] if isinstance(vs, str) else vs)]
        response = client.post("/v1/score/frames", files=parts)
    assert_error(response, status, code)
    assert fake_detector.calls == []  # rejected before any detector call
    assert dbsize(redis_url) == before


def test_frames_must_be_multipart(client: TestClient) -> None:
    assert_error(client.post("/v1/score/frames", json={"goal": "bed"}), 415, "UNSUPPORTED_MEDIA_TYPE")


def test_model_that_fails_to_load_reports_why(
    make_client: Callable[[ScorerSettings], TestClient], scorer_settings: ScorerSettings, tmp_path: Path
) -> None:
    client = make_client(scorer_settings.model_copy(update={"model": str(tmp_path / "missing-model")}))
    ready = client.get("/readyz")
    assert ready.status_code == 503
    assert any("language_model: failed" in r and "missing-model" in r for r in ready.json()["reasons"])
    response = client.post("/v1/score/descriptions", json={"goal": "bed", "frontiers": [OK]})
    assert_error(response, 503, "MODEL_NOT_LOADED")


def test_embedding_mode_without_its_model_is_503(client: TestClient) -> None:
    response = client.post(
        "/v1/score/descriptions", json={"goal": "bed", "mode": "embedding", "frontiers": [OK]}
    )
    assert_error(response, 503, "MODEL_NOT_LOADED")
    assert "not configured" in response.json()["error"]["message"]


def test_ensemble_without_the_embedding_model(client: TestClient) -> None:
    response = client.post(
        "/v1/score/descriptions", json={"goal": "bed", "mode": "ensemble", "frontiers": [OK]}
    )
    assert_error(response, 503, "MODEL_NOT_LOADED")
    # the default (ensemble) falls back to label, and says so
    default = client.post("/v1/score/descriptions", json={"goal": "bed", "frontiers": [OK]})
    assert default.status_code == 200 and default.json()["mode"] == "label"
