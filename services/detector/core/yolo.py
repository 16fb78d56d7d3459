"""The YOLO backend: any ultralytics detection or instance-segmentation weights (``.pt`` or
``.onnx``) from a path.

Segmentation weights (``objnav detector train --task segment``) give each detection its instance
mask (an RLE of the frame's size, ``Detection.mask``): the mapper then localises the object from its
own pixels, never the floor or the furniture in front of it. ``task`` says what the weights must
be: ``auto`` takes what they are; ``detect`` or ``segment`` refuse other weights by name.

Nothing here downloads: ``YOLO_OFFLINE=1`` is set before ultralytics is imported,
and weights are only ever read from the configured file. Class names come from
the weights and are mapped onto objnav's vocabulary (:mod:`.vocabulary`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
from collections.abc import Iterator, Mapping, Sequence
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from objnav.contracts.common import Detection
from objnav.devices import resolve_device
from objnav.files import file_sha256
from objnav.masks import rle_from_bool
from services.detector.core.backend import FrameData, WeightsError
from services.detector.core.onnx_yolo import Boxes
from services.detector.core.runtime import Runtime, weights_for_runtime
from services.detector.core.vocabulary import map_class_names

log = logging.getLogger("objnav.detector")

YOLO = "yolo"
WEIGHT_SUFFIXES = (".pt", ".onnx")


class Task(StrEnum):
    AUTO = "auto"
    DETECT = "detect"
    SEGMENT = "segment"


TASK_FIX = {
    Task.DETECT: "point OBJNAV_DETECTOR_WEIGHTS at box weights, or set OBJNAV_DETECTOR_TASK=auto",
    Task.SEGMENT: "point OBJNAV_DETECTOR_WEIGHTS at segmentation weights (`objnav detector train --task "
    "segment`), or set OBJNAV_DETECTOR_TASK=auto",
}


def check_task(weights_path: Path, found: str, wanted: Task) -> None:
    """Raise :class:`WeightsError` naming the weights when they are not a model of ``wanted``'s task."""
    if found not in (Task.DETECT, Task.SEGMENT):
        raise WeightsError(f"weights at {weights_path} are a {found} model, not detect or segment")
    if wanted != Task.AUTO and found != wanted:
        raise WeightsError(
            f"weights at {weights_path} are a {found} model, but task {wanted} was asked for: "
            + TASK_FIX[wanted]
        )


def import_ultralytics() -> Any:
    """Import ultralytics in offline mode (it must never try to fetch weights or fonts)."""
    os.environ["YOLO_OFFLINE"] = "1"
    import ultralytics

    return ultralytics


def use_cpu_threads(model: Any, threads: int | None) -> None:
    """Run ``model``'s training and validation on ``threads`` torch threads (None: every core).

    Whenever ultralytics selects a CPU device it sets torch to ``os.cpu_count() - 1`` threads,
    one on a 2-core machine, leaving half of it idle (measured there: a YOLOv8n forward and backward
    pass, batch 16 at 320 px, 1.6 s on one thread, 1.0 s on two). Callbacks that run just after
    that choice set the count back.
    """
    import torch

    count = threads or os.cpu_count() or 1

    def _set(_: Any) -> None:
        torch.set_num_threads(count)

    for event in ("on_pretrain_routine_start", "on_train_start", "on_val_start"):
        model.add_callback(event, _set)


@contextlib.contextmanager
def output_to_stderr() -> Iterator[None]:
    """Send ultralytics' logs and progress bars to stderr while a CLI's stdout carries its result."""
    import_ultralytics()
    handlers = [h for h in logging.getLogger("ultralytics").handlers if isinstance(h, logging.StreamHandler)]
    streams = [_set_stream(h, sys.stderr) for h in handlers]
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        for handler, stream in zip(handlers, streams, strict=True):
            if stream is not None:
                _set_stream(handler, stream)


def _set_stream(handler: logging.StreamHandler, stream: Any) -> Any:  # type: ignore[type-arg]
    """``handler.setStream`` that tolerates a closed stream (the stdout ultralytics was imported
    under may be gone, e.g. a test's captured output): a closed stream is neither flushed nor
    restored later (None)."""
    old = handler.stream
    if getattr(old, "closed", False):
        handler.stream = stream
        return None
    if getattr(stream, "closed", False):
        return None
    return handler.setStream(stream)


def check_weights_file(path: Path) -> None:
    """Raise :class:`WeightsError` naming the path and the fix when the file cannot be used."""
    fix = (
        "train weights with `objnav detector train --data DIR --out FILE`, or point "
        "OBJNAV_DETECTOR_WEIGHTS at a YOLO .pt/.onnx file"
    )
    if not path.exists():
        raise WeightsError(f"weights not found at {path}: {fix}")
    if not path.is_file():
        raise WeightsError(f"weights path {path} is not a file: {fix}")
    if not os.access(path, os.R_OK):
        raise WeightsError(f"weights at {path} are not readable (permissions): {fix}")
    if path.suffix.lower() not in WEIGHT_SUFFIXES:
        raise WeightsError(f"weights at {path} must be a .pt or .onnx file: {fix}")


class YoloBackend:
    """Ultralytics YOLO detection or segmentation weights; ``load()`` must succeed before
    ``detect_batch``. ``masks``: segmentation weights attach instance masks (False: boxes only)."""

    kind = YOLO
    channels: tuple[str, ...] = ("rgb",)

    def __init__(
        self,
        weights_path: Path,
        aliases: Mapping[str, str],
        confidence_threshold: float,
        image_size_px: int,
        device: str = "auto",
        iou_threshold: float = 0.7,
        runtime: Runtime = Runtime.PYTORCH,
        onnx_cache_dir: Path | None = None,
        onnx_spinning: bool = False,
        task: Task = Task.AUTO,
        masks: bool = True,
    ) -> None:
        self.weights_path = Path(weights_path)
        self.requested_task = Task(task)
        self.task: str | None = None
        """What the loaded weights are: 'detect' or 'segment'."""
        self.masks = masks
        self.onnx_spinning = onnx_spinning
        self.aliases = dict(aliases)
        self.confidence_threshold = confidence_threshold
        self.image_size_px = image_size_px
        self.requested_device = device
        self.iou_threshold = iou_threshold
        self.requested_runtime = Runtime(runtime)
        self.onnx_cache_dir = onnx_cache_dir
        self.runtime: Runtime | None = None
        self.runtime_note: str | None = None
        """Why the runtime in use is not the one requested (an export that failed), if so."""
        self.runtime_weights_path: Path | None = None
        self.device: str | None = None
        self.source = self.weights_path.stem
        self.model = f"{YOLO}:{self.weights_path.name}"
        self.cache_id = self.model
        self._model: Any = None
        self._names: dict[int, str] = {}
        self._categories: dict[int, str | None] = {}
        self._error: str | None = "not loaded yet"
        self._lock = threading.Lock()

    @property
    def load_error(self) -> str | None:
        return self._error

    @property
    def has_masks(self) -> bool:
        """Whether detections carry instance masks (segmentation weights, masks on)."""
        return self.task == Task.SEGMENT and self.masks

    def load(self) -> None:
        try:
            check_weights_file(self.weights_path)
            digest = file_sha256(self.weights_path)
            self.device = resolve_device(self.requested_device)
            runtime, path, self.runtime_note = weights_for_runtime(
                self.weights_path,
                self.requested_runtime,
                self.device,
                self.image_size_px,
                self.onnx_cache_dir,
                digest,
            )
            model = self._open(runtime, path)
            task = str(getattr(model, "task", "detect"))
            check_task(self.weights_path, task, self.requested_task)
            self.task = task
            self._model = model
            self._names = {int(k): str(v) for k, v in dict(model.names).items()}
            self._categories = map_class_names(self._names, self.aliases)
            self.cache_id = (
                f"{self.model}@{digest[:12]}:conf={self.confidence_threshold:g}:imgsz={self.image_size_px}"
                f":iou={self.iou_threshold:g}:rt={runtime.value}:masks={int(self.has_masks)}"
            )
            self.runtime, self.runtime_weights_path = runtime, path
            self._error = None
            self._predict([np.zeros((self.image_size_px, self.image_size_px, 3), np.uint8)])  # warm up
        except WeightsError as exc:
            self._model = None
            self._error = str(exc)
            raise
        log.info(
            "detector: loaded %s on %s with %s (%d classes)",
            self.weights_path,
            self.device,
            self.runtime,
            len(self._names),
        )

    def _open(self, runtime: Runtime, path: Path) -> Any:
        """onnxruntime alone for ONNX (no ultralytics, no torch in this process); ultralytics otherwise."""
        try:
            if runtime == Runtime.ONNX:
                from services.detector.core.onnx_yolo import OnnxYolo

                return OnnxYolo(path, spinning=self.onnx_spinning)
            return import_ultralytics().YOLO(str(path))  # the task is the checkpoint's own
        except Exception as exc:  # onnxruntime and ultralytics raise many types for a bad file
            raise WeightsError(
                f"cannot load weights at {self.weights_path} ({type(exc).__name__}: {exc}); "
                "is it an ultralytics YOLO detection or segmentation model?"
            ) from None

    def class_map(self) -> dict[str, str | None]:
        return {self._names[i]: category for i, category in sorted(self._categories.items())}

    def _predict(self, rgb_images: Sequence[np.ndarray]) -> list[Boxes]:
        if self.runtime == Runtime.ONNX:
            with self._lock:  # one onnxruntime session, one batch at a time
                return list(
                    self._model.predict(
                        list(rgb_images),
                        self.image_size_px,
                        self.confidence_threshold,
                        self.iou_threshold,
                        masks=self.has_masks,
                    )
                )
        # ultralytics takes numpy images in OpenCV's BGR order.
        bgr = [np.ascontiguousarray(image[:, :, ::-1]) for image in rgb_images]
        with self._lock:  # an ultralytics predictor is not thread-safe
            results = self._model.predict(
                bgr,
                imgsz=self.image_size_px,
                conf=self.confidence_threshold,
                iou=self.iou_threshold,
                device=self.device,
                verbose=False,
                retina_masks=True,  # masks at the image's own size, cut at each box
            )
        return [_boxes_of(result, self.has_masks) for result in results]

    def detect_batch(self, frames: Sequence[FrameData]) -> list[list[Detection]]:
        if self._model is None:
            raise WeightsError(self._error or "model not loaded")
        images = []
        for frame in frames:
            if frame.rgb is None:
                raise ValueError("the YOLO backend needs an rgb image")
            images.append(frame.rgb)
        if not images:
            return []
        return [self._detections(result) for result in self._predict(images)]

    def _detections(self, boxes: Boxes) -> list[Detection]:
        out: list[Detection] = []
        for k, (box, confidence, cls) in enumerate(
            zip(
                boxes.xyxy_px.astype(float),
                boxes.confidence.astype(float),
                boxes.class_id.astype(int),
                strict=True,
            )
        ):
            category = self._categories.get(int(cls))
            if category is None:
                continue
            mask = None
            if boxes.masks is not None:
                if not boxes.masks[k].any():
                    continue  # a box whose mask kept no pixel (ultralytics drops those too)
                mask = rle_from_bool(boxes.masks[k])
            x1, y1, x2, y2 = (round(float(v), 2) for v in box)
            out.append(
                Detection(
                    category=category,
                    confidence=round(float(min(max(confidence, 0.0), 1.0)), 4),
                    box_xyxy_px=(x1, y1, x2, y2),
                    source=self.source,
                    mask=mask,
                )
            )
        return out


def _boxes_of(result: Any, masks: bool) -> Boxes:
    """An ultralytics ``Results`` as plain arrays (with its masks, when asked and present)."""
    boxes = result.boxes
    xyxy, conf, cls = boxes.xyxy.cpu().numpy(), boxes.conf.cpu().numpy(), boxes.cls.cpu().numpy().astype(int)
    instance = None
    if masks:
        height, width = result.orig_shape
        data = result.masks
        instance = (
            np.zeros((0, height, width), bool) if data is None else data.data.cpu().numpy().astype(bool)
        )
    return Boxes(xyxy, conf, cls, instance)
