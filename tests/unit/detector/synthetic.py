"""A tiny synthetic YOLO dataset and weights trained on it, for tests of the YOLO path.

Each 64 x 64 image holds one solid rectangle on a grey background: red is class
``chair``, blue is class ``sofa`` (a VOC spelling that the vocabulary maps to
``couch``). Red and blue swap if a backend feeds RGB where BGR is expected, so
a model trained on them catches a channel-order bug. Training takes ~20-30 s on
2 cores; the weights are kept in pytest's cache directory, keyed by the recipe,
so later sessions reuse them. The tests check behaviour, never the shipped weights.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

SIDE_PX = 64
NAMES = ("chair", "sofa")
COLOURS_RGB = ((220, 30, 30), (30, 30, 220))
RECIPE = "v1-48img-40ep-64px-warmup0-batch8"


def draw(index: int, seed_offset: int = 0) -> tuple[np.ndarray, int, tuple[int, int, int, int]]:
    """Image ``index``: (rgb (64, 64, 3) uint8, class, box x1 y1 x2 y2 in px)."""
    rng = random.Random(index + seed_offset)
    rgb = np.full((SIDE_PX, SIDE_PX, 3), rng.randint(90, 160), np.uint8)
    cls = index % 2
    w, h = rng.randint(20, 36), rng.randint(20, 36)
    x, y = rng.randint(0, SIDE_PX - w), rng.randint(0, SIDE_PX - h)
    rgb[y : y + h, x : x + w] = COLOURS_RGB[cls]
    return rgb, cls, (x, y, x + w, y + h)


def _splits(root: Path, n_train: int, n_val: int) -> list[tuple[str, int, int]]:
    """(split, image count, drawing seed offset) of a YOLO folder, its images/ and labels/ made."""
    splits = [("train", n_train, 0), ("val", n_val, 1000)]
    for split, _, _ in splits:
        (root / "images" / split).mkdir(parents=True, exist_ok=True)
        (root / "labels" / split).mkdir(parents=True, exist_ok=True)
    return splits


def _write_data_yaml(root: Path) -> Path:
    data = {"path": ".", "train": "images/train", "val": "images/val", "names": dict(enumerate(NAMES))}
    (root / "data.yaml").write_text(yaml.safe_dump(data))
    return root


def write_dataset(
    root: Path,
    n_train: int = 48,
    n_val: int = 8,
    prefix: str = "",
    swap_labels: bool = False,
    offset: int = 0,
) -> Path:
    """A YOLO-format folder (images/, labels/, data.yaml) like ``objnav sim dataset`` writes.

    ``prefix`` starts every file name (``objnav sim dataset`` writes ``procgen000012_0003``);
    ``swap_labels`` labels red as ``sofa`` and blue as ``chair`` (a source the model gets wrong);
    ``offset`` shifts the random drawings (other images).
    """
    for split, count, split_offset in _splits(root, n_train, n_val):
        for i in range(count):
            rgb, cls, (x1, y1, x2, y2) = draw(i, split_offset + offset)
            cls = 1 - cls if swap_labels else cls
            Image.fromarray(rgb).save(root / "images" / split / f"{prefix}{i:03d}.png")
            cx, cy = (x1 + x2) / 2 / SIDE_PX, (y1 + y2) / 2 / SIDE_PX
            w, h = (x2 - x1) / SIDE_PX, (y2 - y1) / SIDE_PX
            label = f"{cls} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}\n"
            (root / "labels" / split / f"{prefix}{i:03d}.txt").write_text(label)
    return _write_data_yaml(root)


def trained_weights(cache_dir: Path, epochs: int = 40) -> Path:
    """Weights trained on :func:`write_dataset` (reused from ``cache_dir`` when present)."""
    out = cache_dir / f"{RECIPE}-{epochs}.pt"
    if out.is_file():
        return out
    from services.detector.training import train

    data = write_dataset(cache_dir / "data")
    train(
        data,
        epochs,
        SIDE_PX,
        out,
        run_dir=cache_dir / f"run-{epochs}",
        batch=8,
        workers=0,
        device="cpu",
        extra={"warmup_epochs": 0, "val": False, "mosaic": 0.0},
    )
    return out


SEGMENT_RECIPE = "seg-v1-64img-60ep-64px-warmup0-batch8"


def draw_disc(index: int, seed_offset: int = 0) -> tuple[np.ndarray, int, np.ndarray]:
    """Image ``index`` for segmentation: (rgb, class, (64, 64) bool mask) of one solid ellipse.

    An ellipse leaves a fifth of its box empty, so a mask that is only the box fails the tests."""
    rng = random.Random(index + seed_offset + 77)
    rgb = np.full((SIDE_PX, SIDE_PX, 3), rng.randint(90, 160), np.uint8)
    cls = index % 2
    rx, ry = rng.randint(10, 18), rng.randint(10, 18)
    cx, cy = rng.randint(rx, SIDE_PX - rx), rng.randint(ry, SIDE_PX - ry)
    rows, cols = np.mgrid[0:SIDE_PX, 0:SIDE_PX]
    mask = ((cols + 0.5 - cx) / rx) ** 2 + ((rows + 0.5 - cy) / ry) ** 2 <= 1.0
    rgb[mask] = COLOURS_RGB[cls]
    return rgb, cls, mask


def write_segment_dataset(root: Path, n_train: int = 64, n_val: int = 8) -> Path:
    """A YOLO segmentation folder: each label line is the class and the ellipse's outline polygon
    (normalised x y pairs), as ``objnav sim dataset --task segment`` writes."""
    import cv2

    for split, count, split_offset in _splits(root, n_train, n_val):
        for i in range(count):
            rgb, cls, mask = draw_disc(i, split_offset)
            Image.fromarray(rgb).save(root / "images" / split / f"{i:03d}.png")
            contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            points = max(contours, key=len).reshape(-1, 2) / SIDE_PX
            coords = " ".join(f"{x:.6f} {y:.6f}" for x, y in points)
            (root / "labels" / split / f"{i:03d}.txt").write_text(f"{cls} {coords}\n")
    return _write_data_yaml(root)


def trained_segment_weights(cache_dir: Path, box_weights: Path | None = None, epochs: int = 60) -> Path:
    """YOLOv8n-seg trained on :func:`write_segment_dataset` (reused from ``cache_dir``); from
    ``box_weights`` when given (their layers carry over), else from random weights."""
    start = "from-box" if box_weights is not None else "scratch"
    out = cache_dir / f"{SEGMENT_RECIPE}-{epochs}-{start}.pt"
    if out.is_file():
        return out
    from services.detector.training import train

    data = write_segment_dataset(cache_dir / "seg-data")
    train(
        data,
        epochs,
        SIDE_PX,
        out,
        run_dir=cache_dir / f"seg-run-{epochs}-{start}",
        batch=8,
        workers=0,
        device="cpu",
        initial_weights=box_weights,
        extra={"warmup_epochs": 0, "val": False, "mosaic": 0.0},
        task="segment",
    )
    return out
