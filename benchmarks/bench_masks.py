"""Instance masks on the wire: bytes per frame, and the mapper's localisation time, masks vs boxes.

Frames are rendered by the in-process simulator in validation houses (a full turn of 12 views at
each episode start); the ground-truth detector answers each with and without masks. Reported:
the JSON size of a frame's ``DetectResponse`` (what the detector sends and the orchestrator
forwards to the mapper) with masks and without, the extra bytes, and the mapper core's
``integrate_detections`` time with masks against boxes, measured on the same frames in the
same run (medians; the machine is shared, so ratios matter more than absolute times).

Target (issue 19): mask payload <= 20 KB per frame.

    .venv/bin/python benchmarks/bench_masks.py [--scenes procgen:100000-100011] [--goal couch] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.contracts.common import Action, Camera, Pose
from objnav.contracts.detector import DetectResponse
from objnav.memory_store import MemoryStore
from services.detector.core.backend import FrameData
from services.detector.core.ground_truth import GroundTruthBackend
from services.detector.core.vocabulary import build_aliases
from services.mapper.core.config import MapperConfig
from services.mapper.core.objects import integrate_detections
from services.sim.local import LocalSimClient
from services.sim.settings import SimSettings

TURNS = 12


def _scenes(text: str) -> list[str]:
    kind, _, span = text.partition(":")
    first, _, last = span.partition("-")
    return [f"{kind}:{seed}" for seed in range(int(first), int(last or first) + 1)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="procgen:100000-100011")
    parser.add_argument("--goal", default="couch")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    store = MemoryStore()
    sim = LocalSimClient(SimSettings(), store)  # type: ignore[arg-type]
    with_masks = GroundTruthBackend(build_aliases())
    boxes_only = GroundTruthBackend(build_aliases(), masks=False)
    config = MapperConfig()
    sizes_masks, sizes_boxes, mask_ms, box_ms, detections = [], [], [], [], 0
    try:
        for scene in _scenes(args.scenes):
            step = sim.create_episode(scene, args.goal, 0)
            for turn in range(TURNS):
                frame = store.get_frame(step.frame_key, ["semantic", "depth"])
                meta = store.get_frame_meta(step.frame_key)
                data = FrameData(semantic=frame["semantic"], meta=meta)
                dets = with_masks.detect(data)
                plain = boxes_only.detect(data)
                height, width = frame["semantic"].shape
                for found, sizes in ((dets, sizes_masks), (plain, sizes_boxes)):
                    answer = DetectResponse(
                        frame_key=step.frame_key, model="ground-truth", detections=found,
                        image_width_px=width, image_height_px=height,
                    )
                    sizes.append(len(answer.model_dump_json()))
                detections += len(dets)
                camera, pose = Camera.model_validate(meta["camera"]), Pose.model_validate(meta["pose"])
                for found, times in ((dets, mask_ms), (plain, box_ms)):
                    runs = []
                    for _ in range(args.repeats):
                        tick = time.perf_counter()
                        integrate_detections({}, frame["depth"], found, pose, camera, 0, config)
                        runs.append((time.perf_counter() - tick) * 1000.0)
                    times.append(statistics.median(runs))
                if turn < TURNS - 1:
                    step = sim.act(step.episode_id, Action.TURN_LEFT, step.step)
    finally:
        sim.close()
    extra = [m - b for m, b in zip(sizes_masks, sizes_boxes, strict=True)]
    frames = len(extra)
    where = f"{args.scenes}, {TURNS} views per start, goal {args.goal}"
    print(f"{frames} frames ({where}), {detections} detections")
    print(f"DetectResponse JSON per frame, boxes only: median {statistics.median(sizes_boxes)} B, "
          f"max {max(sizes_boxes)} B")
    print(f"DetectResponse JSON per frame, with masks: median {statistics.median(sizes_masks)} B, "
          f"p95 {sorted(sizes_masks)[int(0.95 * (frames - 1))]} B, max {max(sizes_masks)} B")
    print(f"mask payload per frame (with - without): median {statistics.median(extra)} B, "
          f"max {max(extra)} B; target <= 20000 B: {'met' if max(extra) <= 20000 else 'MISSED'} (max)")
    ratio = statistics.median(mask_ms) / max(statistics.median(box_ms), 1e-9)
    print(f"mapper integrate_detections per frame: masks {statistics.median(mask_ms):.2f} ms, "
          f"boxes {statistics.median(box_ms):.2f} ms, masks / boxes {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
