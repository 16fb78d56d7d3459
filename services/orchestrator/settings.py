"""Settings of the orchestrator (env prefix ``OBJNAV_ORCHESTRATOR_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from objnav.settings import DEFAULT_PORTS, ServiceName, ServiceSettings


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
    request_timeout_s: float = Field(30.0, gt=0, description="Timeout of one call to a service.")
    workers: int = Field(1, ge=1, le=64, description="Worker threads taking episodes of runs posted here.")
    claim_idle_s: float = Field(120.0, gt=0, description="Redo an episode whose worker is silent this long.")
    max_agents: int = Field(16, ge=1, le=1024, description="Robot sessions (/v1/agents) open at once.")
    agent_idle_s: float = Field(
        900.0, gt=0, description="A robot session idle this long is closed when a new one is opened."
    )
