"""``objnav detector eval`` reports each source of frames (procedural, Gibson) on its own."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from objnav.cli import build_parser
from services.detector.evaluation import evaluate, format_table, frame_source, source_name
from tests.unit.detector.synthetic import write_dataset


def test_the_source_of_a_frame_is_the_scene_kind_its_file_name_starts_with() -> None:
    assert frame_source(Path("/d/images/train/procgen000012_0003.jpg")) == "procgen"
    assert frame_source(Path("/d/images/val/gibson_Cosmos_0019.jpg")) == "gibson"
    assert frame_source(Path("/d/images/train/File_kitchen_0001.png")) == "file"
    assert frame_source(Path("/d/images/train/000.png")) == "unknown"


def test_a_folder_is_named_by_source_equals_folder() -> None:
    assert source_name("gibson=/work/data/parts/gibson_eval/Cosmos") == (
        "gibson",
        "/work/data/parts/gibson_eval/Cosmos",
    )
    assert source_name("/work/data/parts/val/100000") == (None, "/work/data/parts/val/100000")
    assert source_name("/data/a=b") == (None, "/data/a=b")  # '=' inside a path is no name
    assert source_name("relative/a=b") == (None, "relative/a=b")


@pytest.mark.slow
def test_figures_per_source_are_those_of_its_frames_alone(tiny_weights: Path, tmp_path: Path) -> None:
    # 'procgen' frames are labelled as the tiny model was trained; 'gibson' frames have chair and
    # sofa swapped, so the model finds (almost) nothing there: the two sources must not be blended.
    good = write_dataset(tmp_path / "good", n_train=1, n_val=12, prefix="procgen000001_")
    bad = write_dataset(
        tmp_path / "bad", n_train=1, n_val=8, prefix="gibson_House_", swap_labels=True, offset=500
    )
    both = evaluate(tiny_weights, [good, bad], 0.25, 64, device="cpu")
    assert both.images == 20
    assert {k: v.images for k, v in both.sources.items()} == {"gibson": 8, "procgen": 12}

    alone_good = evaluate(tiny_weights, good, 0.25, 64, device="cpu")
    alone_bad = evaluate(tiny_weights, bad, 0.25, 64, device="cpu")
    assert list(alone_good.sources) == ["procgen"]
    assert both.sources["procgen"].classes == alone_good.classes
    assert both.sources["gibson"].classes == alone_bad.classes
    assert both.sources["procgen"].goal_mean == alone_good.goal_mean
    for name in ("chair", "couch"):
        per = [both.sources[s].classes[name].instances for s in ("procgen", "gibson")]
        assert both.classes[name].instances == sum(per)
    # mAP50 (the tiny frames' boxes are mostly under 32 x 32 px, so recall counts few of them)
    good_ap = both.sources["procgen"].goal_mean["ap50"]
    bad_ap = both.sources["gibson"].goal_mean["ap50"]
    assert good_ap is not None and bad_ap is not None and good_ap > bad_ap + 0.5
    assert both.goal_mean["ap50"] is not None and bad_ap < both.goal_mean["ap50"] < good_ap

    table = format_table(both)
    assert "source gibson: 8 images" in table and "source procgen: 12 images" in table


@pytest.mark.slow
def test_eval_cli_names_sources_by_folder_and_prints_them_as_json(
    tiny_weights: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a = write_dataset(tmp_path / "a", n_train=1, n_val=4)  # file names carry no scene kind
    b = write_dataset(tmp_path / "b", n_train=1, n_val=6, offset=300)
    args = build_parser().parse_args(
        [
            "detector",
            "eval",
            "--data",
            f"mine={a}",
            str(b),
            "--weights",
            str(tiny_weights),
            "--imgsz",
            "64",
            "--device",
            "cpu",
            "--json",
        ]
    )
    assert args.handler(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["images"] == 10
    assert {k: v["images"] for k, v in report["sources"].items()} == {"mine": 4, "unknown": 6}
    for part in report["sources"].values():
        figures = {"ap50", "ap50_95", "mask_ap50", "mask_ap50_95", "recall", "precision"}
        assert set(part["goal_mean"]) == figures
        assert set(part["classes"]) == {"chair", "couch"}
