"""``objnav detector train | eval | export``: weights for the embedded world (lazy imports)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _extra(args: argparse.Namespace) -> dict[str, object]:
    """``--set optimizer=AdamW --set lr0=0.002``: further ultralytics train arguments (YAML values)."""
    import yaml

    extra: dict[str, object] = {}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set expects KEY=VALUE, got {item!r}")
        extra[key.strip()] = yaml.safe_load(value)
    if args.time_hours:
        extra["time"] = args.time_hours
    return extra


def _train(args: argparse.Namespace) -> int:
    from services.detector.core.yolo import output_to_stderr
    from services.detector.training import train

    with output_to_stderr():
        result = train(
            [Path(d) for d in args.data],
            args.epochs,
            args.imgsz,
            Path(args.out),
            val=[Path(v) for v in args.val] if args.val else None,
            run_dir=Path(args.run_dir) if args.run_dir else None,
            batch=args.batch,
            workers=args.workers,
            device=args.device,
            seed=args.seed,
            amp=args.amp,
            initial_weights=Path(args.weights) if args.weights else None,
            extra=_extra(args),
            threads=args.threads,
            task=args.task,
        )
    print(
        f"weights: {result.weights}  epochs: {result.epochs_done}  time: {result.seconds:.0f} s  "
        f"run: {result.run_dir}{'  (resumed)' if result.resumed else ''}"
    )
    return 0


def _eval(args: argparse.Namespace) -> int:
    from services.detector.core.runtime import Runtime
    from services.detector.core.yolo import output_to_stderr
    from services.detector.evaluation import evaluate, format_table, source_name
    from services.detector.settings import DetectorSettings

    settings = DetectorSettings()
    weights = Path(args.weights) if args.weights else settings.weights
    if not weights.is_file():
        print(f"weights not found at {weights}", file=sys.stderr)
        return 2
    imgsz = args.imgsz or settings.image_size_px
    folders: list[Path] = []
    names: dict[Path, str] = {}
    for item in args.data:
        name, folder = source_name(item)
        folders.append(Path(folder))
        if name:
            names[Path(folder)] = name
    if args.sweep:
        from services.detector.evaluation import sweep_thresholds

        thresholds = [float(t) for t in args.sweep.split(",")]
        with output_to_stderr():
            sweep = sweep_thresholds(
                weights, folders, thresholds, imgsz, args.device, settings.category_aliases
            )
        if args.json:
            print(json.dumps({str(t): v for t, v in sweep.items()}, indent=2))
            return 0
        for threshold, per in sweep.items():
            cells = "  ".join(f"{c}: R {_f(r)} P {_f(p)}" for c, (r, p) in per.items())
            print(f"conf {threshold:4.2f}  {cells}")
        return 0
    with output_to_stderr():
        result = evaluate(
            weights,
            folders,
            args.conf if args.conf is not None else settings.confidence_threshold,
            imgsz,
            device=args.device,
            aliases=settings.category_aliases,
            source_names=names,
            runtime=Runtime(args.runtime) if args.runtime else settings.runtime,
            onnx_cache_dir=settings.onnx_cache_dir,
        )
    print(json.dumps(result.to_dict(), indent=2) if args.json else format_table(result))
    return 0


def _f(value: float | None) -> str:
    return "  -  " if value is None else f"{value:.3f}"


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _export(args: argparse.Namespace) -> int:
    from services.detector.core.yolo import output_to_stderr
    from services.detector.training import export_onnx

    with output_to_stderr():
        out = export_onnx(Path(args.weights), Path(args.out), args.imgsz)
    print(out)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    detector = subparsers.add_parser("detector", help="train, evaluate and export detector weights")
    sub = detector.add_subparsers(dest="detector_command", required=True)

    train = sub.add_parser(
        "train",
        help="train YOLOv8n or YOLOv8n-seg (from ultralytics' definitions, offline) on a YOLO dataset",
    )
    train.add_argument(
        "--task",
        choices=("detect", "segment"),
        default="detect",
        help="boxes, or instance masks (needs `objnav sim dataset --task segment` labels; "
        "--weights may be box weights: their layers carry over)",
    )
    train.add_argument(
        "--data",
        required=True,
        nargs="+",
        help="dataset folder(s) with data.yaml (objnav sim dataset); several are joined",
    )
    train.add_argument(
        "--val",
        default=None,
        nargs="+",
        help="validation folder(s) used during training (else each data.yaml's val)",
    )
    train.add_argument(
        "--time-hours",
        type=float,
        default=None,
        help="train for this long instead of --epochs (ultralytics fits the schedule)",
    )
    train.add_argument("--epochs", type=int, default=40)
    train.add_argument("--imgsz", type=int, default=320, help="training image size in px")
    train.add_argument("--out", required=True, help="where to write the best weights (.pt or .onnx)")
    train.add_argument(
        "--run-dir",
        default=None,
        help="checkpoints (default .objnav/detector-train/<out>);"
        " rerunning the command resumes from its last.pt",
    )
    train.add_argument(
        "--weights",
        default=None,
        help="start from these weights (fine-tune) instead of the definition's random ones",
    )
    train.add_argument("--batch", type=int, default=16)
    train.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="another ultralytics train argument, e.g. --set lr0=0.002 (repeatable)",
    )
    train.add_argument(
        "--workers", type=int, default=2, help="data loader processes (on GPU; ultralytics uses none on CPU)"
    )
    train.add_argument(
        "--threads", type=_positive_int, default=None, help="torch threads on CPU (default: every core)"
    )
    train.add_argument("--device", default="auto", help="auto (GPU if present), cpu, 0, ...")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--amp", action="store_true", help="mixed precision on GPU (its check needs a download)"
    )
    train.set_defaults(handler=_train)

    ev = sub.add_parser("eval", help="mAP per class; recall/precision per goal category")
    ev.add_argument(
        "--data",
        required=True,
        nargs="+",
        metavar="[SOURCE=]DIR",
        help="labelled folder(s) with data.yaml (validation seeds); several are joined, and "
        "figures are also given per source: SOURCE= names a folder's source, else it is "
        "the scene kind that starts each frame's file name (procgen, gibson)",
    )
    ev.add_argument("--weights", default=None, help="weights file (default: the configured ones)")
    ev.add_argument(
        "--conf", type=float, default=None, help="threshold for recall/precision (default: settings)"
    )
    ev.add_argument("--imgsz", type=int, default=None)
    ev.add_argument("--device", default="auto")
    ev.add_argument(
        "--runtime",
        choices=["auto", "pytorch", "onnx"],
        default=None,
        help="default: the service's (OBJNAV_DETECTOR_RUNTIME, auto: onnxruntime on CPU)",
    )
    ev.add_argument(
        "--sweep",
        default=None,
        metavar="C1,C2,...",
        help="instead: recall/precision per goal category at each of these thresholds",
    )
    ev.add_argument("--json", action="store_true", help="machine-readable output")
    ev.set_defaults(handler=_eval)

    ex = sub.add_parser("export", help="export .pt weights to ONNX (dynamic batch)")
    ex.add_argument("--weights", required=True)
    ex.add_argument("--out", required=True)
    ex.add_argument("--imgsz", type=int, default=320)
    ex.set_defaults(handler=_export)
