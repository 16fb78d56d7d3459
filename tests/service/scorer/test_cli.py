"""``objnav score``: group collection, the readable table, and a failure that says why."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from objnav.cli import main
from objnav.contracts.scorer import ScoreFramesResponse
from objnav.testing import free_port
from services.scorer.cli import FILES_GROUP, collect_groups, format_table

PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 64


def test_groups_from_files_and_folders(tmp_path: Path) -> None:
    for name in ("kitchen", "bath"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "b.png").write_bytes(PNG)
        (tmp_path / name / "a.JPG").write_bytes(b"\xff\xd8\xff")
        (tmp_path / name / "notes.txt").write_text("skip me")
    groups = collect_groups([tmp_path / "x.png"], [tmp_path / "kitchen", tmp_path / "bath"])
    assert list(groups) == [FILES_GROUP, "kitchen", "bath"]
    assert [p.name for p in groups["kitchen"]] == ["a.JPG", "b.png"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match=r"no \.png"):
        collect_groups([], [tmp_path / "empty"])
    with pytest.raises(SystemExit):
        collect_groups([], [])


def test_table_lists_groups_best_first(client: TestClient) -> None:
    response = client.post(
        "/v1/score/frames",
        data={"goal": "bed"},
        files=[("living", ("a.png", PNG, "image/png")), ("bedroom", (None, "ep1-1"))],
    )
    result = ScoreFramesResponse.model_validate_json(response.content)
    table = format_table(result)
    lines = table.splitlines()
    assert lines[0].startswith("goal: bed   mode: label")
    assert "fake-detector" in lines[0]
    rows = lines[3:]
    assert len(rows) == 2
    ordered = sorted(result.groups, key=lambda g: -g.score.goal_probability)
    assert [r.split()[0] for r in rows] == [g.group for g in ordered]
    assert "couch, tv" in table and "bed, lamp" in table


def test_scorer_not_running_exits_2_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    image = tmp_path / "a.png"
    image.write_bytes(PNG)
    with pytest.raises(SystemExit) as done:
        main(["score", "--goal", "bed", str(image), "--url", f"http://127.0.0.1:{free_port()}"])
    assert done.value.code == 2  # EXIT_REFUSED: a typed error
    assert "UPSTREAM_UNAVAILABLE" in capsys.readouterr().err
