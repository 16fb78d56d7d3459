"""Settings of the mapper service (env prefix ``OBJNAV_MAPPER_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic_settings import SettingsConfigDict

from objnav.settings import ServiceName, ServiceSettings


class MapperSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.MAPPER
    model_config = SettingsConfigDict(env_prefix="OBJNAV_MAPPER_", extra="ignore")
