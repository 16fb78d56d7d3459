"""Settings of the detector service (env prefix ``OBJNAV_DETECTOR_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic_settings import SettingsConfigDict

from objnav.settings import ServiceName, ServiceSettings


class DetectorSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.DETECTOR
    model_config = SettingsConfigDict(env_prefix="OBJNAV_DETECTOR_", extra="ignore")
