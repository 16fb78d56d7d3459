"""YOLO-format datasets (``images/``, ``labels/``, ``data.yaml``), as ``objnav sim dataset`` writes them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
DATA_YAML_NAMES = ("data.yaml", "dataset.yaml", "data.yml")


@dataclass(frozen=True)
class Dataset:
    """root: the dataset folder; names: class index -> name; train/val: image folders or list files."""

    root: Path
    names: dict[int, str]
    train: list[Path]
    val: list[Path]


def _names(raw: Any) -> dict[int, str]:
    if isinstance(raw, dict):
        return {int(k): str(v) for k, v in raw.items()}
    if isinstance(raw, list):
        return {i: str(v) for i, v in enumerate(raw)}
    raise ValueError(f"data.yaml 'names' must be a list or mapping, got {type(raw).__name__}")


def _paths(root: Path, entry: Any) -> list[Path]:
    if entry is None:
        return []
    entries = entry if isinstance(entry, list) else [entry]
    return [(root / str(e)).resolve() for e in entries]


def load_dataset(folder: Path) -> Dataset:
    """Read ``folder/data.yaml``; relative paths resolve against ``path:`` or the folder itself.

    A data.yaml without ``val`` validates on its ``train`` images; a folder without a
    data.yaml cannot be used (it carries the class names).
    """
    folder = Path(folder).resolve()
    yaml_path = next((folder / n for n in DATA_YAML_NAMES if (folder / n).is_file()), None)
    if yaml_path is None:
        raise FileNotFoundError(
            f"no data.yaml in {folder}: expected `objnav sim dataset --out {folder}` output"
        )
    data = yaml.safe_load(yaml_path.read_text()) or {}
    root = Path(data.get("path") or folder)
    if not root.is_absolute():
        root = (folder / root).resolve()
    train = _paths(root, data.get("train"))
    val = _paths(root, data.get("val") or data.get("validation")) or train
    if not train:
        raise ValueError(f"{yaml_path} names no 'train' images")
    return Dataset(root=root, names=_names(data.get("names")), train=train, val=val)


def write_training_yaml(
    train: Dataset | Sequence[Dataset], val: Dataset | Sequence[Dataset] | None, out: Path
) -> Path:
    """A data.yaml with absolute paths (ultralytics resolves relative ones against its own folder).

    Several datasets (e.g. one ``objnav sim dataset`` folder per house) are joined; their
    class tables must agree. Without ``val``, the training datasets' own ``val`` splits are used.
    """
    trains = [train] if isinstance(train, Dataset) else list(train)
    vals = trains if val is None else ([val] if isinstance(val, Dataset) else list(val))
    names = trains[0].names
    for other in trains + vals:
        if other.names != names:
            raise ValueError(f"class names differ between {trains[0].root} and {other.root}")
    data = {
        "path": str(trains[0].root),
        "train": [str(p) for d in trains for p in d.train],
        "val": [str(p) for d in vals for p in d.val],
        "names": names,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def list_images(sources: list[Path]) -> list[Path]:
    """Images under folders, or listed in ``.txt`` files (one path per line)."""
    images: list[Path] = []
    for source in sources:
        if source.is_dir():
            images += sorted(p for p in source.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
        elif source.suffix == ".txt" and source.is_file():
            for line in source.read_text().splitlines():
                if line.strip():
                    path = Path(line.strip())
                    images.append(path if path.is_absolute() else (source.parent / path).resolve())
    return images


def label_path(image: Path) -> Path:
    """ultralytics' rule: the last ``images`` folder in the path becomes ``labels``, suffix ``.txt``."""
    parts = list(image.parts)
    for i in range(len(parts) - 1, -1, -1):
        if parts[i] == "images":
            parts[i] = "labels"
            break
    return Path(*parts).with_suffix(".txt")


def read_labels(image: Path, width_px: int, height_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth of one image: classes (N,) int and boxes (N, 4) x1 y1 x2 y2 in pixels. A
    segmentation label (``objnav sim dataset --task segment``) gives its outline's extent, as
    ultralytics does."""
    path = label_path(image)
    if not path.is_file():
        return np.zeros(0, int), np.zeros((0, 4))
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    if not rows:
        return np.zeros(0, int), np.zeros((0, 4))
    classes, boxes = [], []
    for row in rows:
        values = [float(v) for v in row[1:]]
        if len(values) == 4:  # a box: cx cy w h
            cx, cy = values[0] * width_px, values[1] * height_px
            w, h = values[2] * width_px, values[3] * height_px
            boxes.append([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
        elif len(values) >= 6 and len(values) % 2 == 0:  # a segment: x y pairs; its box is its extent
            xy = np.array(values).reshape(-1, 2) * [width_px, height_px]
            boxes.append([*xy.min(axis=0), *xy.max(axis=0)])
        else:
            line = " ".join(row)[:80]
            raise ValueError(f"{path}: a label line is neither a box (5 values) nor a polygon: {line}")
        classes.append(int(float(row[0])))
    return np.array(classes, int), np.array(boxes, float).reshape(-1, 4)


GIBSON_HELD_OUT_EVERY = 5


def gibson_detector_split(houses: Sequence[str]) -> tuple[list[str], list[str]]:
    """(detector-train houses, held-out houses): sorted by name, every 5th held out (the 5th,
    10th, ... counting from 1), so 25 houses give 20 and 5. docs/detector.md uses this rule."""
    ordered = sorted(set(houses))
    held = [h for i, h in enumerate(ordered, start=1) if i % GIBSON_HELD_OUT_EVERY == 0]
    return [h for h in ordered if h not in held], held
