"""Detector latency: one 640x480 frame through the service vs the in-process model, batches of 8,
PyTorch vs ONNX (onnxruntime), all measured in the same run.

* service: ``DetectorClient.detect(frame_key)`` against a real uvicorn process and a real
  redis-server; every request uses a new frame key, so nothing is answered from the cache
  (the cached answer is measured on its own line).
* in-process model: ``YoloBackend.detect_batch([frame])`` on the same frames, same weights.
* batch: 8 new frame keys per ``detect_batch`` call (service) or 8 frames per backend call.
* agreement: PyTorch and ONNX detections on the same frames, matched by category with box
  IoU >= 0.9 and confidence within 0.02.

Targets (issue 6): <= 40 ms median per frame at the default image size; the service <= 1.2x
the in-process model.

    .venv/bin/python benchmarks/bench_detector.py [--frames DIR] [--repeats 30]
        [--pt services/detector/weights/yolov8n-objnav.pt] [--onnx .../yolov8n-objnav.onnx]
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import numpy as np
from PIL import Image

from objnav.clients.detector import DetectorClient
from objnav.contracts.common import Detection
from objnav.store import Store, connect
from objnav.testing import ServiceProcess, free_port, redis_server, wait_until
from services.detector.core.backend import FrameData
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
from services.detector.evaluation import iou_matrix
from services.detector.settings import DEFAULT_CONFIDENCE, DEFAULT_IMAGE_SIZE_PX, WEIGHTS_DIR

WIDTH_PX, HEIGHT_PX = 640, 480
BATCH = 8


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000.0)
    return statistics.median(times)


def load_frames(folder: Path | None, count: int) -> list[np.ndarray]:
    """640x480 RGB frames: rendered ones from ``folder`` (resized if needed), else noise."""
    if folder is not None:
        paths = sorted(p for p in folder.rglob("*") if p.suffix.lower() in {".png", ".jpg", ".jpeg"})[:count]
        if paths:
            return [
                np.asarray(Image.open(p).convert("RGB").resize((WIDTH_PX, HEIGHT_PX)), dtype=np.uint8)
                for p in paths
            ]
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (HEIGHT_PX, WIDTH_PX, 3), dtype=np.uint8) for _ in range(count)]


def make_backend(weights: Path, conf: float, imgsz: int) -> YoloBackend:
    backend = YoloBackend(weights, build_aliases(), conf, imgsz, device="cpu")
    backend.load()
    return backend


def agreement(a: list[list[Detection]], b: list[list[Detection]]) -> tuple[int, int]:
    """(matched detections, total detections in either) over all frames."""
    matched = total = 0
    for da, db in zip(a, b, strict=True):
        total += max(len(da), len(db))
        used: set[int] = set()
        for x in da:
            for j, y in enumerate(db):
                if j in used or x.category != y.category or abs(x.confidence - y.confidence) > 0.02:
                    continue
                if iou_matrix(np.array([x.box_xyxy_px]), np.array([y.box_xyxy_px]))[0, 0] >= 0.9:
                    used.add(j)
                    matched += 1
                    break
    return matched, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=Path, default=None, help="folder of rendered frames")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--pt", type=Path, default=WEIGHTS_DIR / "yolov8n-objnav.pt")
    parser.add_argument("--onnx", type=Path, default=WEIGHTS_DIR / "yolov8n-objnav.onnx")
    parser.add_argument("--service-weights", choices=["pt", "onnx"], default="onnx")
    parser.add_argument("--conf", type=float, default=DEFAULT_CONFIDENCE)
    parser.add_argument("--imgsz", type=int, default=DEFAULT_IMAGE_SIZE_PX)
    args = parser.parse_args()

    frames = load_frames(args.frames, 16)
    source = "rendered" if args.frames else "noise"
    print(f"{len(frames)} {source} frames of {WIDTH_PX}x{HEIGHT_PX}, imgsz {args.imgsz}, conf {args.conf}, "
          f"{args.repeats} repeats (medians)")
    backends = {name: make_backend(path, args.conf, args.imgsz) for name, path in
                (("pt", args.pt), ("onnx", args.onnx)) if path.is_file()}
    cycle = itertools.cycle(frames)
    model_ms: dict[str, float] = {}
    batch_ms: dict[str, float] = {}
    batch_repeats = max(5, args.repeats // 3)
    for name, backend in backends.items():
        single = backend.detect_batch
        model_ms[name] = median_ms(lambda f=single: f([FrameData(rgb=next(cycle))]), args.repeats)
        batch = [FrameData(rgb=f) for f in frames[:BATCH]]
        batch_ms[name] = median_ms(lambda b=backend, x=batch: b.detect_batch(x), batch_repeats)
        print(f"in-process {name:>4}: {model_ms[name]:7.1f} ms/frame   batch of {BATCH}: "
              f"{batch_ms[name]:7.1f} ms = {BATCH * 1000 / batch_ms[name]:5.1f} frames/s")
    if {"pt", "onnx"} <= backends.keys():
        inputs = [FrameData(rgb=f) for f in frames]
        matched, total = agreement(backends["pt"].detect_batch(inputs), backends["onnx"].detect_batch(inputs))
        print(f"PyTorch vs ONNX: {matched}/{total} detections agree; ONNX/PyTorch time "
              f"{model_ms['onnx'] / model_ms['pt']:.2f}x")

    service_weights = args.onnx if args.service_weights == "onnx" else args.pt
    with redis_server() as redis, tempfile.TemporaryDirectory() as logs:
        store = Store(connect(redis.url), ttl_s=3600)
        env = {"OBJNAV_DETECTOR_REDIS_URL": redis.url, "OBJNAV_DETECTOR_WEIGHTS": str(service_weights),
               "OBJNAV_DETECTOR_DEVICE": "cpu", "OBJNAV_DETECTOR_IMAGE_SIZE_PX": str(args.imgsz),
               "OBJNAV_DETECTOR_CONFIDENCE_THRESHOLD": str(args.conf), "OBJNAV_DETECTOR_LOG_LEVEL": "warning"}
        proc = ServiceProcess("detector", env, free_port(), Path(logs))
        try:
            proc.wait_responding(120)
            wait_until(lambda: httpx.get(f"{proc.url}/readyz").status_code == 200, 120, "detector ready")
            counter = itertools.count()

            def new_key() -> str:
                return store.put_frame(f"bench-{next(counter)}", {"rgb": next(cycle)})

            with httpx.Client(base_url=proc.url, timeout=30.0) as http:
                client = DetectorClient(http)
                keys_single = [new_key() for _ in range(args.repeats + 2)]
                it = iter(keys_single)
                service_ms = median_ms(lambda: client.detect(next(it)), args.repeats)
                cached_ms = median_ms(lambda: client.detect(keys_single[0]), args.repeats)
                batches = [[new_key() for _ in range(BATCH)] for _ in range(batch_repeats + 2)]
                itb = iter(batches)
                service_batch_ms = median_ms(lambda: client.detect_batch(next(itb)), batch_repeats)
        finally:
            proc.stop()
    base = model_ms[args.service_weights]
    print(f"service ({args.service_weights}): {service_ms:7.1f} ms/frame "
          f"({service_ms / base:.2f}x in-process)   "
          f"batch of {BATCH}: {service_batch_ms:7.1f} ms = {BATCH * 1000 / service_batch_ms:5.1f} frames/s "
          f"({service_batch_ms / batch_ms[args.service_weights]:.2f}x)")
    print(f"service, cached frame: {cached_ms:7.2f} ms")
    print(f"targets: <= 40 ms/frame: {'met' if service_ms <= 40 else 'MISSED'} ({service_ms:.1f} ms); "
          f"service <= 1.2x in-process: {'met' if service_ms <= 1.2 * base else 'MISSED'}")


if __name__ == "__main__":
    main()
