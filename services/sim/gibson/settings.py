"""Where Gibson data lives (env prefix ``OBJNAV_SIM_GIBSON_``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO_ROOT = Path(__file__).resolve().parents[3]
# The 25 Gibson training houses' SemExp file ships inside the package (PROVENANCE.md beside it), so any
# clone or install, in any folder, has `gibson:` scenes.
PACKAGED_DATA = Path(__file__).resolve().parent / "data"


class GibsonSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="OBJNAV_SIM_GIBSON_", extra="ignore")

    data: Path = Field(
        PACKAGED_DATA,
        description="Folder of SemExp *_info.pbz2 files, imported on first use of a house.",
    )
    close_partitions: bool = Field(
        False,
        description="Wall thin partitions (rule 3 of walls.py). Off by default: it closes leaks but "
        "cut exploration coverage on 5 of 5 houses measured (benchmarks/README.md, issue 17).",
    )
    wall_setback_m: float = Field(
        0.10,  # walls.WALL_SETBACK_M (not imported: walls.py loads scipy; a test keeps them equal)
        ge=0.05,
        le=0.30,
        description="Walls stand on cells farther than this from the navigable floor (rule 2 of "
        "walls.py). 0.18 (the agent's radius) widened corridors: nearest-frontier's explored share at "
        "step 250 rose on the 25 training houses, but more frames see goals through wall-less gaps "
        "(benchmarks/README.md, issue 17).",
    )
    scene_dir: Path = Field(
        REPO_ROOT / ".objnav" / "gibson",
        description="objnav's own converted houses (<House>/house.json + floor_<k>.npz).",
    )


@lru_cache(maxsize=1)
def get_gibson_settings() -> GibsonSettings:
    return GibsonSettings()
