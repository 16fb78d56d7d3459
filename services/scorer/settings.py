"""Settings of the scorer service (env prefix ``OBJNAV_SCORER_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from objnav.settings import DEFAULT_PORTS, ServiceName, ServiceSettings


class ScorerSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.SCORER
    model_config = SettingsConfigDict(env_prefix="OBJNAV_SCORER_", extra="ignore")

    detector_url: str = Field(
        f"http://127.0.0.1:{DEFAULT_PORTS[ServiceName.DETECTOR]}",
        description="Detector used for frames whose detections are not cached.",
    )
    detector_timeout_s: float = Field(10.0, gt=0, description="Timeout of one detector call.")
