"""Evaluate YOLO weights on a labelled YOLO-format folder.

Two kinds of figures:

* mAP50 and mAP50-95 per class, from ultralytics' validator (all objects, all
  confidences: the standard COCO-style average precision); for segmentation weights, the same
  for their masks against the labels' polygons (``mask_ap50``, ``mask_ap50_95``).
* Recall and precision per goal category at the deployed confidence threshold,
  for objects of at least 32 x 32 px of area (COCO's "medium" and "large"):
  a ground-truth box counts as found when a detection of its category overlaps
  it with IoU >= 0.5 (greedy, highest confidence first, one detection per box).
  Smaller ground-truth boxes, and detections matching only them, are ignored;
  unmatched detections smaller than the size limit are ignored too.

Figures are given for all frames and, when the frames come from more than one
source, for each source on its own (procedural houses and Gibson houses, say):
a frame's source is the name given to its folder (``--data gibson=DIR``), else
the scene kind that ``objnav sim dataset`` puts at the start of every frame's
file name (``procgen000012_0003.jpg`` -> ``procgen``, ``gibson_Cosmos_0003.jpg``
-> ``gibson``), else ``unknown``.
"""

from __future__ import annotations

import math
import re
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image

from objnav.contracts.common import GOAL_CATEGORIES, Detection
from objnav.devices import resolve_device
from services.detector.core.backend import FrameData
from services.detector.core.runtime import Runtime, weights_for_runtime
from services.detector.core.vocabulary import build_aliases, to_category
from services.detector.core.yolo import YoloBackend, import_ultralytics, use_cpu_threads
from services.detector.datasets import Dataset, list_images, load_dataset, read_labels

MIN_OBJECT_SIDE_PX = 32
MATCH_IOU = 0.5
BATCH = 8
UNKNOWN_SOURCE = "unknown"
_SCENE_KIND = re.compile(r"[a-z]+")


@dataclass
class CategoryFigures:
    ap50: float | None = None
    ap50_95: float | None = None
    mask_ap50: float | None = None
    """Segmentation weights only: mask average precision at IoU 0.5 (the labels' polygons)."""
    mask_ap50_95: float | None = None
    instances: int = 0
    recall: float | None = None
    precision: float | None = None
    objects_ge_32px: int = 0
    detections_ge_32px: int = 0


@dataclass
class SourceEvaluation:
    """The figures of the frames of one source (e.g. ``procgen`` or ``gibson``)."""

    images: int
    classes: dict[str, CategoryFigures] = field(default_factory=dict)
    goal_mean: dict[str, float | None] = field(default_factory=dict)


@dataclass
class Evaluation:
    weights: str
    data: str
    images: int
    confidence_threshold: float
    image_size_px: int
    runtime: str = Runtime.PYTORCH.value
    """The runtime that ran the weights (an ONNX export when 'onnx' with .pt weights)."""
    classes: dict[str, CategoryFigures] = field(default_factory=dict)
    goal_mean: dict[str, float | None] = field(default_factory=dict)
    sources: dict[str, SourceEvaluation] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of boxes a (N, 4) and b (M, 4), x1 y1 x2 y2 -> (N, M)."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    x1 = np.maximum(a[:, None, 0], b[None, :, 0])
    y1 = np.maximum(a[:, None, 1], b[None, :, 1])
    x2 = np.minimum(a[:, None, 2], b[None, :, 2])
    y2 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return np.asarray(inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9))


def _big(boxes: np.ndarray, min_side_px: int) -> np.ndarray:
    if len(boxes) == 0:
        return np.zeros(0, bool)
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    return np.asarray(area >= min_side_px * min_side_px)


def match_counts(
    gt_boxes: np.ndarray, det_boxes: np.ndarray, det_conf: np.ndarray, min_side_px: int = MIN_OBJECT_SIDE_PX
) -> tuple[int, int, int]:
    """(true positives, big ground-truth objects, counted detections) for one category in one image."""
    big_gt = _big(gt_boxes, min_side_px)
    order = np.argsort(-det_conf, kind="stable")
    det_boxes = det_boxes[order]
    ious = iou_matrix(det_boxes, gt_boxes)
    taken = np.zeros(len(gt_boxes), bool)
    tp = counted = 0
    for i in range(len(det_boxes)):
        candidates = np.where(~taken & (ious[i] >= MATCH_IOU))[0]
        if candidates.size:
            j = candidates[np.argmax(ious[i, candidates])]
            taken[j] = True
            if big_gt[j]:
                tp += 1
                counted += 1
            continue  # matched a small object: ignored
        if _big(det_boxes[i : i + 1], min_side_px)[0]:
            counted += 1
    return tp, int(big_gt.sum()), counted


def _ratio(num: int, den: int) -> float | None:
    return round(num / den, 4) if den else None


@dataclass(frozen=True)
class _Image:
    classes: list[str | None]
    boxes: np.ndarray
    detections: list[Detection]


def frame_source(image: Path) -> str:
    """The scene kind at the start of a frame's file name, as ``objnav sim dataset`` writes it."""
    found = _SCENE_KIND.match(image.stem.lower())
    return found.group(0) if found else UNKNOWN_SOURCE


def source_name(text: str) -> tuple[str | None, str]:
    """``"gibson=/data/x"`` -> ``("gibson", "/data/x")``; a bare folder has no name."""
    name, sep, folder = text.partition("=")
    if sep and name and "/" not in name:
        return name.strip(), folder
    return None, text


@dataclass(frozen=True)
class _Frames:
    """The frames to evaluate: images in order, each with its source."""

    names: dict[int, str]
    images: list[Path]
    sources: list[str]

    def by_source(self) -> dict[str, list[int]]:
        out: dict[str, list[int]] = {}
        for i, source in enumerate(self.sources):
            out.setdefault(source, []).append(i)
        return dict(sorted(out.items()))


def _frames(
    data: Path | Sequence[Path], source_names: Mapping[Path, str] | None, aliases: dict[str, str]
) -> _Frames:
    folders = [data] if isinstance(data, Path) else list(data)
    datasets = _load_all(folders)
    named = {Path(k).resolve(): v for k, v in (source_names or {}).items()}
    images: list[Path] = []
    sources: list[str] = []
    for folder, dataset in zip(folders, datasets, strict=True):
        for image in list_images(dataset.val):
            images.append(image)
            sources.append(named.get(Path(folder).resolve()) or frame_source(image))
    names = {i: to_category(n, aliases) or n for i, n in datasets[0].names.items()}
    return _Frames(names, images, sources)


def evaluate(
    weights: Path,
    data: Path | Sequence[Path],
    confidence_threshold: float,
    image_size_px: int,
    device: str = "auto",
    aliases: dict[str, str] | None = None,
    source_names: Mapping[Path, str] | None = None,
    runtime: Runtime = Runtime.PYTORCH,
    onnx_cache_dir: Path | None = None,
) -> Evaluation:
    """Figures for all frames of ``data`` and, when they come from several sources, per source.

    ``source_names`` names the source of a folder's frames (else it comes from the file names).
    ``runtime`` as the service resolves it: the figures are those of the model the service runs.
    """
    given = Path(weights)
    used, weights, _note = weights_for_runtime(
        given, runtime, resolve_device(device), image_size_px, onnx_cache_dir
    )
    table = build_aliases(aliases)
    frames = _frames(data, source_names, table)
    folders = [data] if isinstance(data, Path) else list(data)
    result = Evaluation(
        weights=str(given),
        data=" ".join(str(d) for d in folders),
        images=len(frames.images),
        confidence_threshold=confidence_threshold,
        image_size_px=image_size_px,
        runtime=used.value,
    )
    predictions = _predict_all(
        weights, frames.images, frames.names, confidence_threshold, image_size_px, device, table
    )
    result.classes, result.goal_mean = _figures(
        weights, frames.images, predictions, frames.names, confidence_threshold, image_size_px, device
    )
    groups = frames.by_source()
    for source, idx in groups.items():
        if len(groups) == 1:
            result.sources[source] = SourceEvaluation(len(idx), result.classes, result.goal_mean)
            continue
        classes, goal_mean = _figures(
            weights,
            [frames.images[i] for i in idx],
            [predictions[i] for i in idx],
            frames.names,
            confidence_threshold,
            image_size_px,
            device,
        )
        result.sources[source] = SourceEvaluation(len(idx), classes, goal_mean)
    return result


def _figures(
    weights: Path,
    images: Sequence[Path],
    predictions: Sequence[_Image],
    names: dict[int, str],
    confidence_threshold: float,
    image_size_px: int,
    device: str,
) -> tuple[dict[str, CategoryFigures], dict[str, float | None]]:
    figures = {name: CategoryFigures() for name in names.values()}
    _average_precision(weights, images, image_size_px, device, names, figures)
    _recall_precision(predictions, confidence_threshold, figures)
    goal_mean: dict[str, float | None] = {}
    for key in ("ap50", "ap50_95", "mask_ap50", "mask_ap50_95", "recall", "precision"):
        values = [getattr(figures[c], key) for c in GOAL_CATEGORIES if c in figures]
        present = [v for v in values if v is not None]
        goal_mean[key] = round(float(np.mean(present)), 4) if present else None
    return figures, goal_mean


def _load_all(data: Path | Sequence[Path]) -> list[Dataset]:
    """One or several labelled folders (their class tables must agree)."""
    datasets = [load_dataset(d) for d in ([data] if isinstance(data, Path) else data)]
    for other in datasets[1:]:
        if other.names != datasets[0].names:
            raise ValueError(f"class names differ between {datasets[0].root} and {other.root}")
    return datasets


def _average_precision(
    weights: Path,
    images: Sequence[Path],
    image_size_px: int,
    device: str,
    names: dict[int, str],
    figures: dict[str, CategoryFigures],
) -> None:
    """ultralytics' validator on exactly these images (a list file; labels found beside them)."""
    ultralytics = import_ultralytics()
    with tempfile.TemporaryDirectory(prefix="objnav-eval-") as tmp:
        listing = Path(tmp) / "images.txt"
        listing.write_text("".join(f"{p.resolve()}\n" for p in images))
        yaml_path = Path(tmp) / "data.yaml"
        yaml_path.write_text(
            yaml.safe_dump(
                {"path": tmp, "train": str(listing), "val": str(listing), "names": names}, sort_keys=False
            )
        )
        model = ultralytics.YOLO(str(weights))  # detection or segmentation: the checkpoint says
        use_cpu_threads(model, None)
        metrics = model.val(
            data=str(yaml_path),
            split="val",
            imgsz=image_size_px,
            batch=BATCH,
            device=resolve_device(device),
            plots=False,
            verbose=False,
            project=tmp,
            name="val",
            workers=0,
        )
    box = metrics.box
    for k, cls in enumerate(box.ap_class_index):
        name = names[int(cls)]
        figures[name].ap50 = round(float(box.ap50[k]), 4)
        figures[name].ap50_95 = round(float(box.ap[k]), 4)
    seg = getattr(metrics, "seg", None)
    if model.task == "segment" and seg is not None:
        for k, cls in enumerate(box.ap_class_index):
            name = names[int(cls)]
            figures[name].mask_ap50 = round(float(seg.ap50[k]), 4)
            figures[name].mask_ap50_95 = round(float(seg.ap[k]), 4)


def _predict_all(
    weights: Path,
    images: Sequence[Path],
    names: dict[int, str],
    confidence_threshold: float,
    image_size_px: int,
    device: str,
    aliases: dict[str, str],
) -> list[_Image]:
    backend = YoloBackend(weights, aliases, confidence_threshold, image_size_px, device)
    backend.load()
    out: list[_Image] = []
    for start in range(0, len(images), BATCH):
        chunk = images[start : start + BATCH]
        rgbs = [np.asarray(Image.open(p).convert("RGB")) for p in chunk]
        detections = backend.detect_batch([FrameData(rgb=rgb) for rgb in rgbs])
        for path, rgb, dets in zip(chunk, rgbs, detections, strict=True):
            classes, boxes = read_labels(path, rgb.shape[1], rgb.shape[0])
            out.append(_Image([names.get(int(c)) for c in classes], boxes, dets))
    return out


def _counts(
    predictions: Sequence[_Image], categories: Sequence[str], threshold: float
) -> dict[str, list[int]]:
    """category -> [true positives, objects >= 32 px, counted detections] at ``threshold``."""
    totals = {name: [0, 0, 0] for name in categories}
    for image in predictions:
        for name in categories:
            gt = image.boxes[np.array([c == name for c in image.classes], bool)]
            mine = [d for d in image.detections if d.category == name and d.confidence >= threshold]
            det_boxes = np.array([d.box_xyxy_px for d in mine]).reshape(-1, 4)
            det_conf = np.array([d.confidence for d in mine])
            tp, n_gt, n_det = match_counts(gt, det_boxes, det_conf)
            totals[name][0] += tp
            totals[name][1] += n_gt
            totals[name][2] += n_det
    return totals


def _recall_precision(
    predictions: Sequence[_Image], confidence_threshold: float, figures: dict[str, CategoryFigures]
) -> None:
    for image in predictions:
        for name in image.classes:
            if name is not None:
                figures[name].instances += 1
    for name, (tp, n_gt, n_det) in _counts(predictions, list(figures), confidence_threshold).items():
        figures[name].recall = _ratio(tp, n_gt)
        figures[name].precision = _ratio(tp, n_det)
        figures[name].objects_ge_32px = n_gt
        figures[name].detections_ge_32px = n_det


def sweep_thresholds(
    weights: Path,
    data: Path | Sequence[Path],
    thresholds: Sequence[float],
    image_size_px: int,
    device: str = "auto",
    aliases: dict[str, str] | None = None,
) -> dict[float, dict[str, tuple[float | None, float | None]]]:
    """Recall and precision (objects >= 32 px) per goal category at each threshold, from one pass
    of the model at the lowest threshold (a higher threshold only removes detections)."""
    datasets = _load_all(data)
    table = build_aliases(aliases)
    names = {i: to_category(n, table) or n for i, n in datasets[0].names.items()}
    predictions = _predict_all(
        weights,
        list_images([p for d in datasets for p in d.val]),
        names,
        min(thresholds),
        image_size_px,
        device,
        table,
    )
    goal = [c for c in GOAL_CATEGORIES if c in names.values()]
    out: dict[float, dict[str, tuple[float | None, float | None]]] = {}
    for threshold in sorted(thresholds):
        counts = _counts(predictions, goal, threshold)
        out[threshold] = {c: (_ratio(tp, n_gt), _ratio(tp, n_det)) for c, (tp, n_gt, n_det) in counts.items()}
    return out


def _cell(value: float | None) -> str:
    if value is None or math.isnan(value):
        return "   -  "
    return f"{value:6.3f}"


def _rows(classes: Mapping[str, CategoryFigures], goal_mean: Mapping[str, float | None]) -> list[str]:
    masks = any(f.mask_ap50 is not None for f in classes.values())
    mask_head = f" {'mask50':>6} {'m50-95':>6}" if masks else ""
    lines = [
        f"{'class':<16} {'inst':>5} {'mAP50':>6} {'50-95':>6}{mask_head} {'recall':>6} {'prec':>6}"
        "  (recall/prec: objects >= 32x32 px)",
    ]
    goal = [c for c in GOAL_CATEGORIES if c in classes]
    others = sorted(c for c in classes if c not in GOAL_CATEGORIES)
    for name in goal + others:
        f = classes[name]
        mark = "*" if name in GOAL_CATEGORIES else " "
        mask = f" {_cell(f.mask_ap50)} {_cell(f.mask_ap50_95)}" if masks else ""
        lines.append(
            f"{mark}{name:<15} {f.instances:>5} {_cell(f.ap50)} {_cell(f.ap50_95)}{mask} "
            f"{_cell(f.recall)} {_cell(f.precision)}"
        )
    m = goal_mean
    mask = f" {_cell(m.get('mask_ap50'))} {_cell(m.get('mask_ap50_95'))}" if masks else ""
    lines.append(
        f"{'goal mean (*)':<16} {'':>5} {_cell(m.get('ap50'))} {_cell(m.get('ap50_95'))}{mask} "
        f"{_cell(m.get('recall'))} {_cell(m.get('precision'))}"
    )
    return lines


def format_table(result: Evaluation) -> str:
    """All frames, then (when there are several sources) each source's frames on their own."""
    lines = [
        f"weights {result.weights}  data {result.data}  images {result.images}  "
        f"conf {result.confidence_threshold:g}  imgsz {result.image_size_px}  runtime {result.runtime}",
        f"all frames ({', '.join(f'{k}: {v.images}' for k, v in result.sources.items())})",
        *_rows(result.classes, result.goal_mean),
    ]
    if len(result.sources) > 1:
        for source, part in result.sources.items():
            lines += ["", f"source {source}: {part.images} images", *_rows(part.classes, part.goal_mean)]
    masks = any(p.goal_mean.get("mask_ap50") is not None for p in result.sources.values())
    lines += [
        "",
        "goal mean by source:  mAP50  50-95" + (" mask50 m50-95" if masks else "") + " recall   prec",
    ]
    for source, part in result.sources.items():
        m = part.goal_mean
        mask = f" {_cell(m.get('mask_ap50'))} {_cell(m.get('mask_ap50_95'))}" if masks else ""
        lines.append(
            f"  {source:<18} {_cell(m.get('ap50'))} {_cell(m.get('ap50_95'))}{mask} "
            f"{_cell(m.get('recall'))} {_cell(m.get('precision'))}"
        )
    return "\n".join(lines)
