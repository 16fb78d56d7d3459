"""Settings of the planner service (env prefix ``OBJNAV_PLANNER_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from objnav.settings import ServiceName, ServiceSettings


class PlannerSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.PLANNER
    model_config = SettingsConfigDict(env_prefix="OBJNAV_PLANNER_", extra="ignore")

    cache_entries: int = Field(
        32, ge=0, le=4096,
        description="Distance fields kept in process (one per episode, LRU); 0 disables the cache.",
    )
    update_attempts: int = Field(
        64, ge=1, le=1000,
        description="Compare-and-set attempts of one episode's stuck state when concurrent plans race.",
    )
