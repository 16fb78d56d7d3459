"""Settings of the mapper service (env prefix ``OBJNAV_MAPPER_``)."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from objnav.settings import ServiceName, ServiceSettings
from services.mapper.core.config import MapperConfig


class MapperSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.MAPPER
    model_config = SettingsConfigDict(env_prefix="OBJNAV_MAPPER_", extra="ignore")

    max_step_m: float = Field(
        1.0, gt=0, description="Largest plausible move between two observations (else POSE_JUMP)."
    )
    vision_range_m: float = Field(5.0, gt=0, le=24.0, description="Depth beyond this is not mapped.")
    local_size_cells: int = Field(480, ge=16, le=960, description="Side of the frontier search window.")
    frontier_count: int = Field(4, ge=1, le=32, description="Frontiers returned (best cost-utility).")
    context_max_frames: int = Field(8, ge=1, le=64, description="Frames kept per frontier.")
    png_views: int = Field(4, ge=0, le=64, description="Latest FOV triangles drawn on map.png.")
    update_attempts: int = Field(64, ge=1, le=1000, description="Retries when a concurrent update won.")

    def mapper_config(self) -> MapperConfig:
        return MapperConfig(
            max_step_m=self.max_step_m,
            vision_range_m=self.vision_range_m,
            local_size_cells=self.local_size_cells,
            frontier_count=self.frontier_count,
            context_max_frames=self.context_max_frames,
        )
