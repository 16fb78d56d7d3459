"""Settings of the simulator service (env prefix ``OBJNAV_SIM_``)."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Literal

from pydantic import Field, model_validator
from pydantic_settings import SettingsConfigDict

from objnav.contracts.common import MAX_EPISODE_STEPS
from objnav.settings import ServiceName, ServiceSettings


class SimSettings(ServiceSettings):
    service: ClassVar[ServiceName] = ServiceName.SIM
    model_config = SettingsConfigDict(env_prefix="OBJNAV_SIM_", extra="ignore")

    renderer: Literal["auto", "egl", "tiny"] = Field(
        "auto", description="auto: EGL where its plugin loads, else the software renderer."
    )
    isolate_renderer: Literal["always", "never"] = Field(
        "always",
        description=(
            "always: each scene renders in its own child process, with the time limit; never: in the "
            "service process, no time limit (with EGL only one scene per process: scene_cache_size=1)."
        ),
    )
    render_timeout_s: float = Field(10.0, gt=0, le=600, description="Longest a frame may take (isolated).")
    scene_cache_size: int = Field(4, ge=1, le=64, description="Scenes kept loaded per process.")
    render_workers: int = Field(
        2,
        ge=1,
        le=64,
        description="Render processes kept alive (isolated renderer): each holds about 0.5 GB, mostly "
        "the EGL driver; a loaded scene beyond them restarts its renderer when next rendered (seconds).",
    )
    scene_dir: Path = Field(
        Path("scenes"), description="Where `file:<name>` scenes live (<name>.glb|.obj + .json)."
    )
    frame_ttl_s: int | None = Field(
        None, gt=0, description="Time-to-live of frames in Redis (default: episode_ttl_s); about 35 kB each."
    )
    max_episode_steps: int = Field(MAX_EPISODE_STEPS, ge=1, le=100_000)
    min_start_distance_m: float = Field(3.0, ge=0.0)
    max_start_distance_m: float = Field(30.0, gt=0.0)

    @model_validator(mode="after")
    def _start_range(self) -> SimSettings:
        if self.min_start_distance_m >= self.max_start_distance_m:
            raise ValueError("min_start_distance_m must be below max_start_distance_m")
        return self
