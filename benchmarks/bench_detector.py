"""Detector latency: one 640x480 frame through the service vs the in-process model, batches of 8,
PyTorch vs ONNX (onnxruntime), all measured in the same run.

Service and in-process calls alternate in rounds of short phases, so machine noise hits both alike.

* service: ``DetectorClient.detect(frame_key)`` against a real uvicorn process and a real
  redis-server; every request uses a new frame key, so nothing is answered from the cache
  (the cached answer is measured on its own line).
* in-process model: ``YoloBackend.detect_batch([frame])`` on the same frames, same weights.
* batch: 8 new frame keys per ``detect_batch`` call (service) or 8 frames per backend call.
* agreement: PyTorch and ONNX detections on the same frames, matched by category with box
  IoU >= 0.9 and confidence within 0.02.

* segmentation weights (``--pt`` of ``objnav detector train --task segment``): the masks' bytes on
  the wire, each frame's ``DetectResponse`` JSON with its masks less the same without them; and,
  with ``--baseline BOX.pt``, those box weights' ONNX export timed in process in the same rounds.

Targets (issue 6): <= 40 ms median per frame at the default image size; the service <= 1.2x
the in-process model. Issue 19 (segmentation weights): <= 35 ms per frame through the service, and
masks <= 20 KB per frame on the wire.

    .venv/bin/python benchmarks/bench_detector.py [--frames DIR] [--repeats 30]
        [--pt services/detector/weights/yolov8n-objnav.pt] [--onnx FILE] [--service-weights onnx|pt]
        [--baseline BOX.pt]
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
from objnav.contracts.detector import DetectResponse
from objnav.store import Store, connect
from objnav.testing import ServiceProcess, free_port, redis_server, wait_until
from services.detector.core.backend import FrameData
from services.detector.core.vocabulary import build_aliases
from services.detector.core.yolo import YoloBackend
from services.detector.evaluation import iou_matrix
from services.detector.settings import DEFAULT_CONFIDENCE, DEFAULT_IMAGE_SIZE_PX, WEIGHTS_DIR
from services.detector.training import export_onnx

WIDTH_PX, HEIGHT_PX = 640, 480
BATCH = 8
PHASE_PAUSE_S = 1.0
"""Between phases, so the previous runtime's worker threads (which spin for a while after a call)
are idle before the next phase starts on the same 2 cores."""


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


def mask_bytes(backend: YoloBackend, frames: list[np.ndarray]) -> list[int]:
    """Per frame: the bytes its detections' masks add to the DetectResponse JSON."""
    out = []
    for rgb in frames:
        (dets,) = backend.detect_batch([FrameData(rgb=rgb)])
        sizes = []
        for found in (dets, [d.model_copy(update={"mask": None}) for d in dets]):
            answer = DetectResponse(frame_key="bench", model=backend.model, detections=found,
                                    image_width_px=rgb.shape[1], image_height_px=rgb.shape[0])
            sizes.append(len(answer.model_dump_json()))
        out.append(sizes[0] - sizes[1])
    return out


def timed_ms(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return (time.perf_counter() - start) * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=Path, default=None, help="folder of rendered frames")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--pt", type=Path, default=WEIGHTS_DIR / "yolov8n-objnav.pt")
    parser.add_argument("--onnx", type=Path, default=None,
                        help="ONNX weights (default: exported from --pt into a temporary folder)")
    parser.add_argument("--service-weights", choices=["onnx", "pt"], default="onnx",
                        help="what the service runs (default: onnx, the CPU default runtime)")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="box weights timed (ONNX, in process) in the same rounds, e.g. the shipped ones")
    parser.add_argument("--conf", type=float, default=DEFAULT_CONFIDENCE)
    parser.add_argument("--imgsz", type=int, default=DEFAULT_IMAGE_SIZE_PX)
    args = parser.parse_args()

    exported = tempfile.TemporaryDirectory()
    if args.onnx is None and args.pt.is_file():
        args.onnx = export_onnx(args.pt, Path(exported.name) / f"{args.pt.stem}.onnx", args.imgsz)
    frames = load_frames(args.frames, 16)
    source = "rendered" if args.frames else "noise"
    print(f"{len(frames)} {source} frames of {WIDTH_PX}x{HEIGHT_PX}, imgsz {args.imgsz}, conf {args.conf}, "
          f"{args.repeats} repeats, in 3 rounds (medians, ms)")
    baseline = None
    if args.baseline is not None:
        baseline = export_onnx(args.baseline, Path(exported.name) / f"baseline-{args.baseline.stem}.onnx",
                               args.imgsz)
    backends = {name: make_backend(path, args.conf, args.imgsz) for name, path in
                (("pt", args.pt), ("onnx", args.onnx), ("baseline-onnx", baseline))
                if path is not None and path.is_file()}
    service_weights = args.onnx if args.service_weights == "onnx" else args.pt
    batch_repeats = max(5, args.repeats // 3)
    single: dict[str, list[float]] = {name: [] for name in [*backends, "service", "cached"]}
    batched: dict[str, list[float]] = {name: [] for name in [*backends, "service"]}
    with redis_server() as redis, tempfile.TemporaryDirectory() as logs:
        store = Store(connect(redis.url), ttl_s=3600)
        env = {"OBJNAV_DETECTOR_REDIS_URL": redis.url, "OBJNAV_DETECTOR_WEIGHTS": str(service_weights),
               "OBJNAV_DETECTOR_RUNTIME": "onnx" if args.service_weights == "onnx" else "pytorch",
               "OBJNAV_DETECTOR_DEVICE": "cpu", "OBJNAV_DETECTOR_IMAGE_SIZE_PX": str(args.imgsz),
               "OBJNAV_DETECTOR_CONFIDENCE_THRESHOLD": str(args.conf), "OBJNAV_DETECTOR_LOG_LEVEL": "warning"}
        proc = ServiceProcess("detector", env, free_port(), Path(logs))
        try:
            proc.wait_responding(120)
            wait_until(lambda: httpx.get(f"{proc.url}/readyz").status_code == 200, 120, "detector ready")
            counter = itertools.count()

            def new_key(rgb: np.ndarray) -> str:
                return store.put_frame(f"bench-{next(counter)}", {"rgb": rgb})

            with httpx.Client(base_url=proc.url, timeout=30.0) as http:
                client = DetectorClient(http)
                warm = new_key(frames[0])
                client.detect(warm)
                for b in backends.values():
                    b.detect_batch([FrameData(rgb=frames[0])])
                # Rounds of short phases (each runtime alone, then the service alone), so machine
                # noise is shared while two runtimes' worker threads never compete with each other.
                rounds = 3
                per_round = max(1, args.repeats // rounds)
                frame_no = itertools.count()
                for _ in range(rounds):
                    for name, b in backends.items():
                        time.sleep(PHASE_PAUSE_S)
                        for _ in range(per_round):
                            one = [FrameData(rgb=frames[next(frame_no) % len(frames)])]
                            single[name].append(timed_ms(lambda b=b, x=one: b.detect_batch(x)))
                        for _ in range(max(1, batch_repeats // rounds)):
                            inputs = [FrameData(rgb=frames[next(frame_no) % len(frames)])
                                      for _ in range(BATCH)]
                            batched[name].append(timed_ms(lambda b=b, x=inputs: b.detect_batch(x)))
                    time.sleep(PHASE_PAUSE_S)
                    for _ in range(per_round):
                        key = new_key(frames[next(frame_no) % len(frames)])
                        single["service"].append(timed_ms(lambda k=key: client.detect(k)))
                        single["cached"].append(timed_ms(lambda k=key: client.detect(k)))
                    for _ in range(max(1, batch_repeats // rounds)):
                        keys = [new_key(frames[next(frame_no) % len(frames)]) for _ in range(BATCH)]
                        batched["service"].append(timed_ms(lambda k=keys: client.detect_batch(k)))
        finally:
            proc.stop()

    med = {name: statistics.median(v) for name, v in single.items()}
    med_batch = {name: statistics.median(v) for name, v in batched.items()}
    for name in [*backends, "service"]:
        label = f"service ({args.service_weights})" if name == "service" else f"in-process {name}"
        print(f"{label:<18} {med[name]:7.1f} ms/frame   batch of {BATCH}: {med_batch[name]:7.1f} ms = "
              f"{BATCH * 1000 / med_batch[name]:5.1f} frames/s")
    base = med[args.service_weights]
    print(f"service / in-process {args.service_weights}: {med['service'] / base:.2f}x per frame, "
          f"{med_batch['service'] / med_batch[args.service_weights]:.2f}x per batch of {BATCH}")
    print(f"service, cached frame: {med['cached']:.2f} ms")
    if "baseline-onnx" in backends and "onnx" in backends:
        print(f"in-process onnx / baseline onnx ({args.baseline.name}): "
              f"{med['onnx'] / med['baseline-onnx']:.2f}x per frame")
    if "onnx" in backends and backends["onnx"].has_masks:
        extra = mask_bytes(backends["onnx"], frames)
        print(f"masks on the wire (DetectResponse JSON with masks - without), {len(frames)} frames: "
              f"median {statistics.median(extra):.0f} B, max {max(extra)} B; target <= 20000 B: "
              f"{'met' if max(extra) <= 20000 else 'MISSED'}")
    if {"pt", "onnx"} <= backends.keys():
        inputs = [FrameData(rgb=f) for f in frames]
        matched, total = agreement(backends["pt"].detect_batch(inputs), backends["onnx"].detect_batch(inputs))
        print(f"PyTorch vs ONNX: {matched}/{total} detections agree (same category, IoU >= 0.9, "
              f"confidence within 0.02); ONNX / PyTorch time {med['onnx'] / med['pt']:.2f}x per frame, "
              f"{med_batch['onnx'] / med_batch['pt']:.2f}x per batch")
    print(f"targets: <= 40 ms/frame through the service: {'met' if med['service'] <= 40 else 'MISSED'} "
          f"({med['service']:.1f} ms); service <= 1.2x in-process: "
          f"{'met' if med['service'] <= 1.2 * base else 'MISSED'} ({med['service'] / base:.2f}x)")
    if "onnx" in backends and backends["onnx"].has_masks:
        print(f"segmentation target (issue 19): <= 35 ms/frame through the service: "
              f"{'met' if med['service'] <= 35 else 'MISSED'} ({med['service']:.1f} ms)")


if __name__ == "__main__":
    main()
