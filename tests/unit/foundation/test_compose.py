"""docker-compose.yml agrees with the code (Docker's engine cannot run here, so check the file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from objnav.registry import SERVICES
from objnav.settings import API_TOKEN_ENV

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    loaded: dict[str, Any] = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    return loaded


def test_every_service_and_redis_is_present(compose: dict[str, Any]) -> None:
    assert set(compose["services"]) >= {"redis", *(name.value for name in SERVICES)}


def test_redis_is_persistent_and_healthchecked(compose: dict[str, Any]) -> None:
    redis = compose["services"]["redis"]
    assert redis["image"].startswith("redis:")
    command = " ".join(redis["command"])
    assert "--appendonly yes" in command
    # the password comes from OBJNAV_REDIS_PASSWORD through stdin, never as an argument
    assert "requirepass" in command and "redis-server -" in command
    assert "${OBJNAV_REDIS_PASSWORD" not in command  # compose would put the value on argv
    assert redis["environment"]["OBJNAV_REDIS_PASSWORD"].startswith("${OBJNAV_REDIS_PASSWORD:?")
    assert redis["ports"] == ["127.0.0.1:6390:6379"]
    assert any(v.endswith(":/data") for v in redis["volumes"])
    check = " ".join(redis["healthcheck"]["test"])
    assert "ping" in check and "REDISCLI_AUTH=" in check and " -a " not in check


@pytest.mark.parametrize("name", [n.value for n in SERVICES])
def test_service_matches_its_settings(compose: dict[str, Any], name: str) -> None:
    spec = SERVICES[name]  # type: ignore[index]
    cls = spec.settings_class()
    prefix = cls.env_prefix()
    service = compose["services"][name]
    assert service["command"] == ["objnav", "serve", name]
    port = spec.default_port
    assert service["ports"] == [f"127.0.0.1:{port}:{port}"]  # published on loopback only
    env: dict[str, str] = service["environment"]
    assert env.pop(API_TOKEN_ENV).startswith("${OBJNAV_API_TOKEN:?")  # required: they bind 0.0.0.0
    for key in env:
        assert key.startswith(prefix), f"{key} lacks the prefix {prefix}"
        assert key[len(prefix) :].lower() in cls.model_fields, f"{key} is not a setting of {cls.__name__}"
    assert env[f"{prefix}HOST"] == "0.0.0.0"
    assert int(env[f"{prefix}PORT"]) == port
    assert env[f"{prefix}REDIS_URL"].startswith("redis://:${OBJNAV_REDIS_PASSWORD")
    assert "@redis:6379/" in env[f"{prefix}REDIS_URL"]
    check = " ".join(service["healthcheck"]["test"])
    assert f":{port}/readyz" in check
    assert service["depends_on"]["redis"]["condition"] == "service_healthy"
    for key, value in env.items():
        if key.endswith("_URL") and not key.endswith("REDIS_URL"):
            peer = key[len(prefix) : -len("_URL")].lower()
            assert value == f"http://{peer}:{SERVICES[peer].default_port}"  # type: ignore[index]
            assert service["depends_on"].get(peer, {}).get("condition") in (None, "service_healthy")


def test_orchestrator_waits_for_every_service(compose: dict[str, Any]) -> None:
    depends = compose["services"]["orchestrator"]["depends_on"]
    for name in SERVICES:
        if name.value != "orchestrator":
            assert depends[name.value]["condition"] == "service_healthy"


def test_dockerfile_installs_the_pinned_requirements_and_both_packages() -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    for needle in ("requirements.txt", "requirements-nodeps.txt", "COPY objnav", "COPY services"):
        assert needle in dockerfile


def test_scalable_workers_share_the_orchestrators_settings(compose: dict[str, Any]) -> None:
    worker = compose["services"]["worker"]
    assert worker["command"][:2] == ["objnav", "worker"] and "--forever" in worker["command"]
    assert worker["environment"] == compose["services"]["orchestrator"]["environment"]
    assert "ports" not in worker  # scaled replicas must not fight over a host port
    assert worker["depends_on"]["orchestrator"]["condition"] == "service_healthy"
