"""A clone of this repository in an empty folder, with no sibling folders (no ``../shared``), has
``gibson:`` scenes and passes the Gibson importer and scene tests.

Kept cheap: ``git clone`` of the committed HEAD (local, seconds), then one import of the packaged
SemExp file and two of the Gibson test files, run inside the clone with the clone's own code.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
GIBSON_TESTS = [
    "tests/unit/gibson/test_importer.py",
    "tests/unit/gibson/test_scene.py::test_every_training_house_keeps_the_agent_off_walls_and_furniture",
]
LIST_SCENES = """
from services.sim.gibson.importer import all_scene_ids
from services.sim.gibson.settings import GibsonSettings
s = GibsonSettings()
print(s.data.resolve())
print(",".join(all_scene_ids(s.data, s.scene_dir)))
"""


def _clean_env(clone: Path) -> dict[str, str]:
    """This process's environment, pointing at the clone, with no Gibson data set elsewhere."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("OBJNAV_SIM_GIBSON_")}
    env["PYTHONPATH"] = str(clone)
    return env


def test_a_clone_with_no_siblings_has_gibson_scenes_and_passes_the_gibson_tests(tmp_path: Path) -> None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.fail(f"{ROOT} is not a git checkout: this test clones it")
    empty = tmp_path / "empty"
    empty.mkdir()
    clone = empty / "objnav"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True, timeout=120)
    assert sorted(p.name for p in empty.iterdir()) == ["objnav"]  # no siblings
    env = _clean_env(clone)
    listed = subprocess.run(
        [sys.executable, "-c", LIST_SCENES], cwd=clone, env=env, capture_output=True, text=True, timeout=300
    )
    assert listed.returncode == 0, listed.stderr[-3000:]
    data_dir, scenes = listed.stdout.strip().splitlines()[-2:]
    assert Path(data_dir).is_relative_to(clone), data_dir
    houses = {s.split(":", 1)[1].split("/")[0] for s in scenes.split(",")}
    assert all(s.startswith("gibson:") for s in scenes.split(",")) and len(houses) == 25, scenes
    tests = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *GIBSON_TESTS],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert tests.returncode == 0, tests.stdout[-3000:] + tests.stderr[-2000:]
    assert (
        str(clone)
        in subprocess.run(
            [sys.executable, "-c", "import services.sim.gibson.settings as s; print(s.__file__)"],
            cwd=clone,
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        ).stdout
    )  # the clone's code ran, not this checkout's
