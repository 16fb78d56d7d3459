"""The packaged SemExp training file, found through the same setting the simulator uses."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.sim.gibson.importer import import_info
from services.sim.gibson.settings import GibsonSettings

TRAIN_FILE = "train_info.pbz2"


@pytest.fixture(scope="session")
def gibson_file() -> Path:
    path = GibsonSettings().data / TRAIN_FILE
    if not path.is_file():
        pytest.fail(f"{path} is missing: set OBJNAV_SIM_GIBSON_DATA to the folder holding {TRAIN_FILE}")
    return path


@pytest.fixture(scope="session")
def gibson_scene_dir(gibson_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gibson-scenes")
    import_info(gibson_file, out)
    return out
