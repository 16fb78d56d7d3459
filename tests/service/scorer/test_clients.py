"""The HTTP client and the in-process client: same methods, same types, same numbers."""

from __future__ import annotations

import httpx
import pytest
from fastapi.testclient import TestClient

from objnav.clients.detector import DetectorClient
from objnav.clients.scorer import ScorerClient
from objnav.contracts.scorer import (
    FrontierObjects,
    ScoreDescriptionsRequest,
    ScoreFramesResponse,
    ScoreOptions,
    ScoreResponse,
    UploadedImage,
)
from objnav.errors import ObjnavError
from services.scorer.local import LocalScorer
from services.scorer.settings import ScorerSettings
from tests.service.scorer.conftest import FakeDetectorTransport

PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 64
REQUEST = ScoreDescriptionsRequest(
    goal="toilet",
    mode="thesis",
    frontiers=[
        FrontierObjects(id="a", objects=["sink", "towel"]),
        FrontierObjects(id="b", objects=["bed", "lamp"]),
    ],
)


def test_http_and_local_agree(client: TestClient, scorer_settings: ScorerSettings) -> None:
    remote = ScorerClient(client).score_descriptions(REQUEST)
    local = LocalScorer(scorer_settings).score_descriptions(REQUEST)
    assert isinstance(remote, ScoreResponse) and isinstance(local, ScoreResponse)
    for r, lo in zip(remote.frontiers, local.frontiers, strict=True):
        assert r.id == lo.id and r.sentences == lo.sentences
        assert r.goal_probability == pytest.approx(lo.goal_probability, abs=1e-9)
    assert remote.model == local.model


def test_typed_errors_reach_the_caller(client: TestClient, scorer_settings: ScorerSettings) -> None:
    bad = REQUEST.model_copy(update={"mode": "nope"})
    with pytest.raises(ObjnavError) as remote:
        ScorerClient(client).score_descriptions(bad)
    with pytest.raises(ObjnavError) as local:
        LocalScorer(scorer_settings).score_descriptions(bad)
    assert remote.value.code == local.value.code == "UNKNOWN_MODE"


def test_frames_through_both_clients(client: TestClient, scorer_settings: ScorerSettings) -> None:
    options = ScoreOptions(goal="tv", labels=["tv", "bed"])
    groups = {"living": [UploadedImage("a.png", PNG, "image/png")], "bedroom": ["ep1-1", "ep1-2"]}
    remote = ScorerClient(client).score_frames(options, groups)
    detector = httpx.Client(transport=FakeDetectorTransport(), base_url="http://detector")
    local = LocalScorer(scorer_settings, DetectorClient(detector)).score_frames(options, groups)
    for result in (remote, local):
        assert isinstance(result, ScoreFramesResponse)
        # over HTTP, text parts (frame keys) travel before files: compare groups by name
        assert {g.group for g in result.groups} == {"living", "bedroom"}
        by_group = {g.group: g for g in result.groups}
        assert by_group["bedroom"].score.description.per_frame == [["bed", "lamp"], ["nightstand", "bed"]]
        assert by_group["living"].frames[0].name == "a.png"
    assert {g.group: g.score.goal_probability for g in remote.groups} == pytest.approx(
        {g.group: g.score.goal_probability for g in local.groups}
    )


def test_local_without_detector_says_so(scorer_settings: ScorerSettings) -> None:
    with pytest.raises(ObjnavError) as failure:
        LocalScorer(scorer_settings).score_frames(ScoreOptions(goal="bed"), {"g": ["ep1-1"]})
    assert failure.value.code == "UPSTREAM_UNAVAILABLE"


def test_reserved_group_names_are_refused_client_side(client: TestClient) -> None:
    with pytest.raises(ValueError):
        ScorerClient(client).score_frames(ScoreOptions(goal="bed"), {"labels": ["ep1-1"]})
