"""YOLOv8 detection and instance segmentation on onnxruntime alone: letterbox, one session run,
class-aware NMS in numpy.

The same steps as ultralytics' predictor for a dynamic ONNX export (rectangular letterbox to a
multiple of the stride, grey 114 padding, RGB in [0, 1]; best class per box above the confidence,
class-offset NMS, at most 300 boxes, boxes scaled back and clipped), without importing ultralytics
or torch: a detector process on onnxruntime holds about 0.5 GB less (benchmarks/bench_memory.py).
Class names, the stride and the task come from the export's metadata. A segmentation export has a
second output, the mask prototypes: each kept box's mask is its coefficients times the prototypes,
the letterbox padding cut off, resized to the image (bilinear), positive logits inside its box (as
ultralytics' ``retina_masks``).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

PAD_VALUE = 114
MAX_DETECTIONS = 300
MAX_NMS_BOXES = 30_000
CLASS_OFFSET_PX = 7680.0
"""ultralytics' ``max_wh``: boxes of different classes never overlap after this offset."""


@dataclass(frozen=True)
class Boxes:
    """One image's detections: ``xyxy_px`` (N, 4) float32 in the original image, ``confidence`` (N,),
    ``class_id`` (N,) int; from a segmentation model, ``masks`` (N, H, W) bool at the image's size."""

    xyxy_px: np.ndarray
    confidence: np.ndarray
    class_id: np.ndarray
    masks: np.ndarray | None = None


@dataclass(frozen=True)
class Letterbox:
    image: np.ndarray
    """(H', W', 3) uint8 RGB, resized and padded."""
    gain_xy: tuple[float, float]
    pad_xy_px: tuple[int, int]


def letterbox(rgb: np.ndarray, size_px: int, stride_px: int) -> Letterbox:
    """Resize ``rgb`` (H, W, 3) to fit ``size_px`` and pad to a multiple of ``stride_px`` (centred)."""
    height, width = rgb.shape[:2]
    ratio = min(size_px / height, size_px / width)
    new_w, new_h = max(round(width * ratio), 1), max(round(height * ratio), 1)
    dw, dh = (size_px - new_w) % stride_px / 2, (size_px - new_h) % stride_px / 2
    image = (
        rgb
        if (new_w, new_h) == (width, height)
        else cv2.resize(rgb, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    )
    top, bottom = round(dh - 0.1), round(dh + 0.1)
    left, right = round(dw - 0.1), round(dw + 0.1)
    image = cv2.copyMakeBorder(image, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(PAD_VALUE,) * 3)
    return Letterbox(image, (new_w / width, new_h / height), (left, top))


def nms(boxes_xyxy: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression, highest score first (torchvision's rule)."""
    x1, y1, x2, y2 = boxes_xyxy.T
    areas = (x2 - x1) * (y2 - y1)
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    while order.size:
        i = int(order[0])
        keep.append(i)
        rest = order[1:]
        w = np.clip(np.minimum(x2[i], x2[rest]) - np.maximum(x1[i], x1[rest]), 0, None)
        h = np.clip(np.minimum(y2[i], y2[rest]) - np.maximum(y1[i], y1[rest]), 0, None)
        inter = w * h
        iou = inter / (areas[i] + areas[rest] - inter)
        order = rest[iou <= iou_threshold]
    return np.asarray(keep, dtype=np.int64)


def decode(
    prediction: np.ndarray, confidence_threshold: float, iou_threshold: float, num_classes: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``prediction`` (4 + C [+ M], A): centre-size boxes, class scores, then (segmentation) M mask
    coefficients -> kept (xyxy, conf, cls, coefficients (K, M); M = 0 for detection)."""
    classes = prediction.shape[0] - 4 if num_classes is None else num_classes
    scores = prediction[4 : 4 + classes].T  # (A, C)
    best = scores.max(axis=1)
    candidates = best > confidence_threshold
    boxes_xywh = prediction[:4].T[candidates]
    coefficients = prediction[4 + classes :].T[candidates]
    class_id = scores[candidates].argmax(axis=1)
    confidence = best[candidates]
    if confidence.size > MAX_NMS_BOXES:
        top = np.argsort(-confidence, kind="stable")[:MAX_NMS_BOXES]
        boxes_xywh, class_id, confidence = boxes_xywh[top], class_id[top], confidence[top]
        coefficients = coefficients[top]
    half = boxes_xywh[:, 2:4] / 2
    xyxy = np.concatenate([boxes_xywh[:, :2] - half, boxes_xywh[:, :2] + half], axis=1)
    keep = nms(xyxy + class_id[:, None] * CLASS_OFFSET_PX, confidence, iou_threshold)[:MAX_DETECTIONS]
    return xyxy[keep], confidence[keep], class_id[keep], coefficients[keep]


def instance_masks(
    coefficients: np.ndarray,
    prototypes: np.ndarray,
    box: Letterbox,
    input_hw_px: tuple[int, int],
    xyxy_px: np.ndarray,
    size_hw_px: tuple[int, int],
) -> np.ndarray:
    """(K, H, W) bool masks of K detections: ``coefficients`` (K, M) times ``prototypes`` (M, h, w)
    over the letterboxed input of ``input_hw_px``; the padding cut off, each resized to the image
    (``size_hw_px``) and kept inside its box ``xyxy_px`` (image pixels)."""
    height, width = size_hw_px
    out = np.zeros((len(coefficients), height, width), bool)
    if len(coefficients) == 0:
        return out
    channels, proto_h, proto_w = prototypes.shape
    logits = (coefficients.astype(np.float32) @ prototypes.reshape(channels, -1)).reshape(
        -1, proto_h, proto_w
    )
    scale_y, scale_x = proto_h / input_hw_px[0], proto_w / input_hw_px[1]
    left, top = box.pad_xy_px
    x0, x1 = left * scale_x, (left + width * box.gain_xy[0]) * scale_x
    y0, y1 = top * scale_y, (top + height * box.gain_xy[1]) * scale_y
    # the content's part of the prototype grid, mapped onto the image by an affine resize
    to_image = np.array(
        [
            [width / (x1 - x0), 0.0, -x0 * width / (x1 - x0)],
            [0.0, height / (y1 - y0), -y0 * height / (y1 - y0)],
        ],
        np.float32,
    )
    for k, (logit, (bx1, by1, bx2, by2)) in enumerate(zip(logits, xyxy_px, strict=True)):
        c0, c1 = max(math.floor(bx1), 0), min(math.ceil(bx2), width)
        r0, r1 = max(math.floor(by1), 0), min(math.ceil(by2), height)
        if c1 <= c0 or r1 <= r0:
            continue
        shifted = to_image.copy()
        shifted[0, 2] -= c0
        shifted[1, 2] -= r0
        # pixel centres: cv2 maps pixel (i + 0.5) of the source onto (i + 0.5) of the destination
        shifted[:, 2] += 0.5 * (shifted[:, :2].sum(axis=1) - 1.0)
        patch = cv2.warpAffine(
            logit, shifted, (c1 - c0, r1 - r0), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        cols = np.arange(c0, c1) + 0.5
        rows = np.arange(r0, r1) + 0.5
        inside = ((rows >= by1) & (rows < by2))[:, None] & ((cols >= bx1) & (cols < bx2))[None, :]
        out[k, r0:r1, c0:c1] = (patch > 0) & inside
    return out


def read_metadata(session: Any) -> tuple[dict[int, str], int]:
    """(class names, stride) written by ultralytics' export into the model's metadata."""
    meta = session.get_modelmeta().custom_metadata_map
    if "names" not in meta:
        raise ValueError("the ONNX model has no 'names' metadata: export it with ultralytics")
    names = ast.literal_eval(meta["names"])
    if not isinstance(names, dict):
        raise ValueError("the ONNX model's 'names' metadata is not a mapping")
    return {int(k): str(v) for k, v in names.items()}, int(meta.get("stride", 32))


class OnnxYolo:
    """An exported YOLOv8 detection or segmentation model on onnxruntime's CPU provider."""

    def __init__(self, path: Path, threads: int = 0, spinning: bool = False) -> None:
        """``spinning``: onnxruntime's intra-op threads busy-wait for more work after each run
        (its default). On a machine whose cores the sim's renderer and the mapper share, that
        wait takes the CPU they need; off, a step through the services was 2-10 ms shorter here
        (benchmarks/README.md, issue 23)."""
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads
        options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
        self.session = onnxruntime.InferenceSession(
            str(path), sess_options=options, providers=["CPUExecutionProvider"]
        )
        self.names, self.stride_px = read_metadata(self.session)
        self.input_name = self.session.get_inputs()[0].name
        task = self.session.get_modelmeta().custom_metadata_map.get("task", "detect")
        self.task = str(task)

    def predict(
        self,
        rgb_images: list[np.ndarray],
        size_px: int,
        confidence_threshold: float,
        iou_threshold: float,
        masks: bool = True,
    ) -> list[Boxes]:
        """Detections of each (H, W, 3) uint8 RGB image; images of one shape run as one batch. With a
        segmentation export and ``masks``, each carries its instance masks."""
        out: list[Boxes | None] = [None] * len(rgb_images)
        by_shape: dict[tuple[int, ...], list[int]] = {}
        for i, image in enumerate(rgb_images):
            by_shape.setdefault(image.shape, []).append(i)
        for indices in by_shape.values():
            boxes = [letterbox(rgb_images[i], size_px, self.stride_px) for i in indices]
            batch = np.stack([b.image for b in boxes]).transpose(0, 3, 1, 2).astype(np.float32) / 255.0
            outputs = self.session.run(None, {self.input_name: batch})
            predictions = outputs[0]
            prototypes = outputs[1] if self.task == "segment" and len(outputs) > 1 else None
            for n, (i, box) in enumerate(zip(indices, boxes, strict=True)):
                size_hw = rgb_images[i].shape[:2]
                xyxy, confidence, class_id, coefficients = decode(
                    predictions[n], confidence_threshold, iou_threshold, len(self.names)
                )
                xyxy = _to_image(xyxy, box, size_hw)
                instance = None
                if prototypes is not None and masks:
                    instance = instance_masks(
                        coefficients, prototypes[n], box, batch.shape[2:], xyxy, size_hw
                    )
                out[i] = Boxes(xyxy, confidence, class_id, instance)
        return [b for b in out if b is not None]


def _to_image(xyxy: np.ndarray, box: Letterbox, size_hw_px: tuple[int, ...]) -> np.ndarray:
    """Letterboxed-input boxes scaled back to the image and clipped to it."""
    xyxy = xyxy.copy()
    xyxy[:, [0, 2]] = (xyxy[:, [0, 2]] - box.pad_xy_px[0]) / box.gain_xy[0]
    xyxy[:, [1, 3]] = (xyxy[:, [1, 3]] - box.pad_xy_px[1]) / box.gain_xy[1]
    xyxy[:, [0, 2]] = xyxy[:, [0, 2]].clip(0, size_hw_px[1])
    xyxy[:, [1, 3]] = xyxy[:, [1, 3]].clip(0, size_hw_px[0])
    return xyxy
