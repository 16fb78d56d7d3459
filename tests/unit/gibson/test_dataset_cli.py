"""``objnav sim dataset --scenes gibson:...``: labelled frames of training houses for the detector."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from objnav.cli import main as objnav_main
from services.sim.core.dataset import CLASS_NAMES
from services.sim.gibson.cli import expand_scenes


def test_gibson_star_expands_to_every_training_house() -> None:
    scenes = expand_scenes("procgen:1, gibson:*")
    assert scenes[0] == "procgen:1" and len(scenes) == 26 and "gibson:Allensville" in scenes


def test_dataset_frames_from_gibson_houses(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    with pytest.raises(SystemExit) as done:
        objnav_main(["sim", "dataset", "--scenes", "gibson:Benevolence,gibson:Hiteman", "--frames", "3",
                     "--val-fraction", "0.5", "--out", str(out)])  # fmt: skip
    assert done.value.code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames_by_kind"] == {"gibson": 6} and summary["val_scenes"] == ["gibson:Hiteman"]
    train = sorted(p.name for p in (out / "images" / "train").iterdir())
    assert train == [f"gibson_Benevolence_{j:04d}.jpg" for j in range(3)]
    labels = [line.split() for p in (out / "labels").rglob("*.txt") for line in p.read_text().splitlines()]
    assert labels and all(0 <= int(cols[0]) < len(CLASS_NAMES) for cols in labels)
    assert all(0.0 <= float(v) <= 1.0 for cols in labels for v in cols[1:])


def test_gibson_episodes_cli_writes_a_reproducible_habitat_file(tmp_path: Path) -> None:
    from services.sim.gibson.episodes import read_habitat_episodes

    paths = [tmp_path / "a.json.gz", tmp_path / "b.json.gz"]
    for path in paths:
        with pytest.raises(SystemExit) as done:
            objnav_main(["sim", "gibson-episodes", "--scenes", "gibson:Allensville,gibson:Hiteman",
                         "--per-house", "3", "--seed", "4", "--out", str(path)])  # fmt: skip
        assert done.value.code == 0
    assert paths[0].read_bytes() == paths[1].read_bytes()  # same bytes: the run id stays the same
    episodes = read_habitat_episodes(paths[0])
    assert [e.scene for e in episodes] == ["gibson:Allensville"] * 3 + ["gibson:Hiteman"] * 3


def test_gibson_episodes_cli_names_an_unknown_house(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as done:
        objnav_main(
            ["sim", "gibson-episodes", "--scenes", "gibson:Atlantis", "--out", str(tmp_path / "x.json")]
        )
    assert done.value.code == 2
    assert "Atlantis" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
