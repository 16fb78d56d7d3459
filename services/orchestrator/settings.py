"""Settings of the orchestrator (env prefix ``OBJNAV_ORCHESTRATOR_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from objnav.settings import DEFAULT_PORTS, MEBIBYTE, ServiceName, ServiceSettings
from services.orchestrator.retry import DEFAULT_FIRST_BACKOFF_S, DEFAULT_MAX_BACKOFF_S, DEFAULT_RETRY_WINDOW_S


def _url(name: ServiceName) -> str:
    return f"http://127.0.0.1:{DEFAULT_PORTS[name]}"


class OrchestratorSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.ORCHESTRATOR
    model_config = SettingsConfigDict(env_prefix="OBJNAV_ORCHESTRATOR_", extra="ignore")

    sim_url: str = Field(_url(ServiceName.SIM), description="Base URL of the sim service.")
    mapper_url: str = Field(_url(ServiceName.MAPPER), description="Base URL of the mapper service.")
    detector_url: str = Field(_url(ServiceName.DETECTOR), description="Base URL of the detector.")
    scorer_url: str = Field(_url(ServiceName.SCORER), description="Base URL of the scorer service.")
    planner_url: str = Field(_url(ServiceName.PLANNER), description="Base URL of the planner service.")
    max_json_body_bytes: int = Field(
        8 * MEBIBYTE, gt=0, description="Largest JSON body: runs carry their Habitat episodes inline."
    )
    max_json_values: int = Field(
        100_000,
        gt=0,
        description="Most values in a JSON body (a SemExp Habitat episode has 22: about 4,500 inline).",
    )
    request_timeout_s: float = Field(30.0, gt=0, description="Timeout of one call to a service.")
    retry_window_s: float = Field(
        DEFAULT_RETRY_WINDOW_S,
        ge=0,
        le=3600,
        description="Retry a call that fails transiently (service or Redis down) for this long.",
    )
    retry_first_backoff_s: float = Field(
        DEFAULT_FIRST_BACKOFF_S, gt=0, le=60, description="First wait between retries (then doubled)."
    )
    retry_max_backoff_s: float = Field(
        DEFAULT_MAX_BACKOFF_S, gt=0, le=600, description="Longest wait between two retries."
    )
    workers: int = Field(1, ge=1, le=64, description="Worker threads taking episodes of runs posted here.")
    claim_idle_s: float = Field(120.0, gt=0, description="Redo an episode whose worker is silent this long.")
    max_agents: int = Field(16, ge=1, le=1024, description="Robot sessions (/v1/agents) open at once.")
    agent_idle_s: float = Field(
        900.0, gt=0, description="A robot session idle this long is closed when a new one is opened."
    )
