"""Settings of the sim service (env prefix ``OBJNAV_SIM_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic_settings import SettingsConfigDict

from objnav.settings import ServiceName, ServiceSettings


class SimSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.SIM
    model_config = SettingsConfigDict(env_prefix="OBJNAV_SIM_", extra="ignore")
