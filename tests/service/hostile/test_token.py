"""The optional shared token: checked by every service, sent by every client, required off loopback."""

from __future__ import annotations

import httpx
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from objnav.clients.base import auth_headers
from objnav.clients.mapper import MapperClient
from objnav.contracts.orchestrator import DetectorKind
from objnav.errors import ObjnavError
from services.mapper.app import create_app as mapper_app
from services.mapper.settings import MapperSettings
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import http_ports
from services.planner.settings import PlannerSettings

TOKEN = "a-token-of-24-characters"


def typed(response: object) -> tuple[int, str]:
    body = response.json()  # type: ignore[attr-defined]
    return response.status_code, body["error"]["code"]  # type: ignore[attr-defined]


def test_with_a_token_every_route_but_health_needs_it(redis_url: str) -> None:
    with TestClient(mapper_app(MapperSettings(redis_url=redis_url, api_token=TOKEN))) as client:
        assert client.get("/healthz").status_code == 200
        assert client.get("/readyz").status_code == 200
        for path in ("/v1/episodes/ep/frontiers", "/openapi.json", "/metrics"):
            refused = client.get(path)
            assert typed(refused) == (401, "UNAUTHORIZED") and refused.headers["www-authenticate"] == "Bearer"
        assert typed(client.get("/v1/episodes/ep/frontiers", headers=auth_headers("wrong-token-123456"))) == (
            401,
            "UNAUTHORIZED",
        )
        body = b"x" * 10_000_000  # refused before the body is read, whatever its size
        assert typed(client.post("/v1/episodes/ep/observations", content=body)) == (401, "UNAUTHORIZED")
        allowed = client.get("/v1/episodes/ep/frontiers", headers=auth_headers(TOKEN))
        assert typed(allowed) == (404, "EPISODE_NOT_FOUND")


def test_the_typed_client_sends_the_token(redis_url: str) -> None:
    with TestClient(mapper_app(MapperSettings(redis_url=redis_url, api_token=TOKEN))) as client:
        client.headers.update(auth_headers(TOKEN))
        with pytest.raises(ObjnavError) as info:
            MapperClient(client).frontiers("ep")  # type: ignore[arg-type]  # a TestClient is an httpx.Client
        assert info.value.code == "EPISODE_NOT_FOUND"


def test_the_orchestrators_clients_carry_the_token() -> None:
    settings = OrchestratorSettings(api_token=TOKEN)
    with http_ports(settings, DetectorKind.YOLO) as wired:
        for port in (wired.ports.sim, wired.ports.mapper, wired.ports.planner, wired.ports.scorer):
            http: httpx.Client = port.http  # type: ignore[attr-defined]
            assert http.headers["authorization"] == f"Bearer {TOKEN}"


def test_a_token_is_required_off_loopback_and_must_be_long_enough() -> None:
    with pytest.raises(ValidationError, match="OBJNAV_API_TOKEN"):
        PlannerSettings(host="0.0.0.0")
    with pytest.raises(ValidationError, match="at least 16"):
        PlannerSettings(host="0.0.0.0", api_token="short")
    assert PlannerSettings(host="0.0.0.0", api_token=TOKEN).api_token is not None
    assert PlannerSettings(host="::1").api_token is None  # loopback: optional
