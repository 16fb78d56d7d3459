"""``objnav planner plan --local`` on a map file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objnav.cli import main


def test_plan_on_a_map_file_prints_the_action(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = np.zeros((3, 200, 200), bool)
    grid[0, 90, :] = grid[0, 110, :] = True
    path = tmp_path / "map.npy"
    np.save(path, grid)
    with pytest.raises(SystemExit) as done:
        main(["planner", "plan", "--map", str(path), "--pose", "0,0,3.14159", "--goal", "100,140", "--local"])
    assert done.value.code == 0
    assert capsys.readouterr().out.startswith(("turn_left", "turn_right"))
    with pytest.raises(SystemExit) as done:
        main(["planner", "plan", "--map", str(path), "--pose", "0,0,0", "--goal", "100,340", "--local"])
    assert done.value.code == 2 and "GOAL_OUTSIDE_MAP" in capsys.readouterr().err
