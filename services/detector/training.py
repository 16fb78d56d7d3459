"""Train YOLOv8n (boxes) or YOLOv8n-seg (instance masks) on objnav's rendered frames, offline,
resumable; export to ONNX.

Training builds the network from ``yolov8n.yaml`` or ``yolov8n-seg.yaml`` (ultralytics' model
definitions, random initial weights), or starts from given weights: nothing is downloaded. Box
weights can start a segmentation model: every layer of the same name and shape carries over (the
backbone, the neck, the box and class branches); the mask branches start untrained. A run keeps
its checkpoints in ``run_dir``; running the same command again resumes from ``weights/last.pt``.
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from objnav.devices import resolve_device
from services.detector.core.runtime import export_onnx as export_onnx  # re-exported: the CLI and tests
from services.detector.core.yolo import import_ultralytics, use_cpu_threads
from services.detector.datasets import load_dataset, write_training_yaml

log = logging.getLogger("objnav.detector")
MODEL_DEFINITIONS = {"detect": "yolov8n.yaml", "segment": "yolov8n-seg.yaml"}
"""The model definition of each task (``segment`` needs segmentation labels: ``objnav sim dataset
--task segment``)."""


@dataclass(frozen=True)
class TrainResult:
    weights: Path
    run_dir: Path
    epochs_done: int
    seconds: float
    resumed: bool


def default_run_dir(out: Path) -> Path:
    return Path(".objnav") / "detector-train" / out.stem


def _finished(last: Path) -> bool:
    """ultralytics marks a completed run's checkpoint with ``epoch = -1`` (optimizer stripped)."""
    import torch

    checkpoint = torch.load(last, map_location="cpu", weights_only=False)
    return int(checkpoint.get("epoch", -1)) < 0


def epochs_done(run_dir: Path) -> int:
    results = run_dir / "results.csv"
    if not results.is_file():
        return 0
    return max(0, len([r for r in results.read_text().splitlines() if r.strip()]) - 1)


def _initial_model(ultralytics: Any, task: str, initial_weights: Path | None) -> tuple[Any, bool | str]:
    """(model, ultralytics' ``pretrained``): the task's definition with random weights, the given
    weights to fine-tune, or (weights of another task, e.g. box weights for a segmentation model) the
    definition with every layer of theirs of the same name and shape."""
    if task not in MODEL_DEFINITIONS:
        raise ValueError(f"task {task!r}: one of {', '.join(MODEL_DEFINITIONS)}")
    if initial_weights is None:
        return ultralytics.YOLO(MODEL_DEFINITIONS[task], task=task), False
    model = ultralytics.YOLO(str(initial_weights))
    if model.task != task:
        return ultralytics.YOLO(MODEL_DEFINITIONS[task], task=task), str(initial_weights)
    return model, True


def train(
    data: Path | Sequence[Path],
    epochs: int,
    image_size_px: int,
    out: Path,
    *,
    val: Path | Sequence[Path] | None = None,
    run_dir: Path | None = None,
    batch: int = 16,
    workers: int = 2,
    device: str = "auto",
    seed: int = 0,
    patience: int = 100,
    amp: bool = False,
    initial_weights: Path | None = None,
    extra: dict[str, Any] | None = None,
    threads: int | None = None,
    task: str = "detect",
) -> TrainResult:
    """Train (or resume) and copy the best checkpoint to ``out`` (``.pt``, or ``.onnx`` exported).

    ``amp`` stays off by default: ultralytics' AMP check wants to download a model,
    which fails offline. On CPU, ``threads`` torch threads (None: every core) do the work; ultralytics
    loads the data in the same process there (it ignores ``workers`` on CPU).
    """
    ultralytics = import_ultralytics()
    run_dir = (run_dir or default_run_dir(out)).resolve()
    last = run_dir / "weights" / "last.pt"
    started = time.monotonic()
    resumed = last.is_file()
    if resumed:
        if _finished(last):
            log.info("%s: training already finished; copying its best weights", run_dir)
        else:
            log.info("resuming %s after epoch %d", last, epochs_done(run_dir))
            model = ultralytics.YOLO(str(last))
            use_cpu_threads(model, threads)
            model.train(resume=True, workers=workers)
    else:
        datas = [data] if isinstance(data, Path) else list(data)
        vals = None if val is None else ([val] if isinstance(val, Path) else list(val))
        yaml_path = write_training_yaml(
            [load_dataset(d) for d in datas],
            None if vals is None else [load_dataset(v) for v in vals],
            run_dir.parent / f"{run_dir.name}.yaml",
        )
        model, pretrained = _initial_model(ultralytics, task, initial_weights)
        use_cpu_threads(model, threads)
        model.train(
            data=str(yaml_path),
            epochs=epochs,
            imgsz=image_size_px,
            batch=batch,
            workers=workers,
            device=resolve_device(device),
            project=str(run_dir.parent),
            name=run_dir.name,
            exist_ok=True,
            pretrained=pretrained,
            plots=False,
            amp=amp,
            seed=seed,
            deterministic=True,
            patience=patience,
            cache="ram",
            verbose=False,
            **(extra or {}),
        )
    best = run_dir / "weights" / "best.pt"
    if not best.is_file():
        best = last
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".onnx":
        export_onnx(best, out, image_size_px)
    else:
        shutil.copyfile(best, out)
    return TrainResult(out, run_dir, epochs_done(run_dir), time.monotonic() - started, resumed)
