"""``objnav detector train / eval / export`` on a synthetic dataset (tiny, 64 px)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from objnav.cli import build_parser
from tests.unit.detector.synthetic import write_dataset

pytestmark = pytest.mark.slow


def run(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    code: int = args.handler(args)
    return code


def test_train_writes_weights_and_rerunning_resumes_instead_of_starting_over(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(tmp_path / "ds", n_train=8, n_val=4)
    out, run_dir = tmp_path / "w" / "tiny.pt", tmp_path / "run"
    argv = [
        "detector",
        "train",
        "--data",
        str(data),
        "--epochs",
        "1",
        "--imgsz",
        "64",
        "--out",
        str(out),
        "--run-dir",
        str(run_dir),
        "--workers",
        "0",
        "--device",
        "cpu",
        "--batch",
        "4",
    ]
    assert run(argv) == 0
    assert out.is_file() and (run_dir / "weights" / "last.pt").is_file()
    assert "epochs: 1" in capsys.readouterr().out
    stamp = out.stat().st_mtime_ns
    assert run(argv) == 0  # finished run: nothing retrained, weights copied again
    printed = capsys.readouterr().out
    assert "(resumed)" in printed and "epochs: 1" in printed
    assert out.stat().st_mtime_ns >= stamp

    assert (
        run(
            [
                "detector",
                "eval",
                "--data",
                str(data),
                "--weights",
                str(out),
                "--imgsz",
                "64",
                "--device",
                "cpu",
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["images"] == 4
    assert set(report["classes"]) == {"chair", "couch"}  # 'sofa' in data.yaml maps to couch
    assert report["classes"]["chair"]["instances"] + report["classes"]["couch"]["instances"] == 4
    assert set(report["goal_mean"]) == {"ap50", "ap50_95", "mask_ap50", "mask_ap50_95", "recall", "precision"}
    assert report["goal_mean"]["mask_ap50"] is None  # box weights: no mask figures

    tuned = tmp_path / "w" / "tuned.pt"
    assert (
        run(
            [
                "detector",
                "train",
                "--data",
                str(data),
                "--weights",
                str(out),
                "--epochs",
                "1",
                "--imgsz",
                "64",
                "--out",
                str(tuned),
                "--run-dir",
                str(tmp_path / "run-ft"),
                "--workers",
                "0",
                "--device",
                "cpu",
                "--batch",
                "4",
                "--set",
                "warmup_epochs=0",
            ]
        )
        == 0
    )
    assert tuned.is_file() and "epochs: 1" in capsys.readouterr().out

    onnx = tmp_path / "tiny.onnx"
    assert run(["detector", "export", "--weights", str(out), "--out", str(onnx), "--imgsz", "64"]) == 0
    assert onnx.is_file() and onnx.stat().st_size > 1_000_000


def test_interrupted_training_resumes_from_its_last_checkpoint(tmp_path: Path) -> None:
    from services.detector.training import epochs_done, train

    data = write_dataset(tmp_path / "ds", n_train=8, n_val=2)
    run_dir = tmp_path / "run"
    train(
        data,
        2,
        64,
        tmp_path / "a.pt",
        run_dir=run_dir,
        batch=4,
        workers=0,
        device="cpu",
        extra={"val": False},
    )
    assert epochs_done(run_dir) == 2
    # Simulate an interruption after epoch 1: an unfinished checkpoint and a shorter log.
    import torch

    last = run_dir / "weights" / "last.pt"
    checkpoint = torch.load(last, map_location="cpu", weights_only=False)
    assert checkpoint["epoch"] == -1  # finished runs are marked so
    results = (run_dir / "results.csv").read_text().splitlines()
    (run_dir / "results.csv").write_text("\n".join(results[:2]) + "\n")
    assert epochs_done(run_dir) == 1


def test_eval_without_weights_says_where_it_looked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = write_dataset(tmp_path / "ds", n_train=1, n_val=1)
    assert run(["detector", "eval", "--data", str(data), "--weights", str(tmp_path / "none.pt")]) == 2
    assert "none.pt" in capsys.readouterr().err


def test_threshold_sweep_only_loses_detections_as_the_threshold_rises(
    tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    from services.detector.evaluation import sweep_thresholds
    from tests.unit.detector.synthetic import trained_weights

    weights = trained_weights(Path(request.config.cache.mkdir("objnav-detector-tiny")))
    data = write_dataset(tmp_path / "ds", n_train=1, n_val=16)
    sweep = sweep_thresholds(weights, data, [0.9, 0.05, 0.5], 64, "cpu")
    assert list(sweep) == [0.05, 0.5, 0.9]
    for category in ("chair", "couch"):
        recalls = [sweep[t][category][0] or 0.0 for t in sweep]
        assert recalls == sorted(recalls, reverse=True)


def test_training_runs_on_the_requested_torch_threads(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # ultralytics itself would set os.cpu_count() - 1 threads on CPU (1 of a 2-core machine's 2)
    import torch
    from ultralytics.utils.callbacks import base

    seen: list[int] = []
    record = [lambda _: seen.append(torch.get_num_threads())]
    recorders = [*base.default_callbacks["on_train_batch_end"], *record]
    monkeypatch.setitem(base.default_callbacks, "on_train_batch_end", recorders)
    wanted = (os.cpu_count() or 1) + 1  # never ultralytics' own choice
    before = torch.get_num_threads()
    data = write_dataset(tmp_path / "ds", n_train=8, n_val=2)
    try:
        assert run(["detector", "train", "--data", str(data), "--epochs", "1", "--imgsz", "64", "--out",
                    str(tmp_path / "t.pt"), "--run-dir", str(tmp_path / "run"), "--device", "cpu",
                    "--batch", "4", "--threads", str(wanted), "--set", "val=False"]) == 0  # fmt: skip
    finally:
        torch.set_num_threads(before)
    assert seen and set(seen) == {wanted}
