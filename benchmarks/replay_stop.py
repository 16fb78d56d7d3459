"""Why an episode stopped where it did: replay it to its ``stop`` and range the stop frame's goal
detections, the configured detector's and ground truth's, as the mapper does.

    .venv/bin/python benchmarks/replay_stop.py EPISODE_DIR [EPISODE_DIR ...] [--png OUT_DIR]

EPISODE_DIR is one folder of an ``objnav eval --out`` run (``episodes/<key>/`` with ``result.json`` and
``trajectory.json``). Its recorded actions are replayed in the in-process simulator up to the final
``stop`` (the simulator is deterministic), and the stop frame goes to the detector configured by
``OBJNAV_DETECTOR_*`` (default: the shipped yolo weights) and to the ground-truth detector. For each
detection of the goal category: its box, confidence, the map cells it lands on (the mapper's own
``detection_cells``: its mask, else the box rule) and their range from the pose (nearest, 5th,
10th, 25th and 50th percentile). A detector whose nearest range is well under ground truth's put
the goal on something in front of it; both under the success distance with the agent outside the
region means the scene renders the object past its goal channel (``objnav sim audit``, overhang).
``--png`` writes the stop frame beside a copy with the detector's detections (red) and ground
truth's (green): mask outlines, or boxes for a box-only model.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from objnav.contracts.common import Action, Camera, Detection, Pose
from objnav.contracts.sim import ScenePose
from objnav.masks import mask_indices
from objnav.memory_store import MemoryStore
from services.detector.local import LocalDetectorClient
from services.detector.settings import BackendKind, DetectorSettings
from services.mapper.core.config import MapperConfig
from services.mapper.core.context import cells_xy_m
from services.mapper.core.objects import detection_cells
from services.sim.local import LocalSimClient
from services.sim.settings import SimSettings

PERCENTILES = (0, 5, 10, 25, 50)


def ranges_m(
    depth_m: np.ndarray, det: Detection, pose: Pose, camera: Camera, config: MapperConfig
) -> np.ndarray:
    """Distances from the pose to each distinct map cell the detection lands on."""
    cells = np.unique(detection_cells(depth_m, det, pose, camera, config))
    geo = config.geometry
    x_m, y_m = cells_xy_m(geo, *np.divmod(cells, geo.size_cells))
    return np.hypot(x_m - pose.x_m, y_m - pose.y_m)


def replay(sim: LocalSimClient, result: dict[str, Any], actions: list[str]) -> Any:
    """The simulator's step before the episode's final ``stop``."""
    start = result.get("start_scene")
    step = sim.create_episode(
        result["scene"],
        result["goal"],
        result["episode_index"],
        start_scene=ScenePose(**start) if start else None,
    )
    for action in actions[:-1] if actions and actions[-1] == "stop" else actions:
        step = sim.act(step.episode_id, Action(action), step.step)
    return step


def draw(path: Path, rgb: np.ndarray, found: dict[str, list[Detection]], goal: str) -> None:
    import cv2

    out = rgb.copy()
    for name, colour in (("detector", (255, 0, 0)), ("ground truth", (0, 255, 0))):
        for det in found[name]:
            if det.category != goal:
                continue
            x1, y1, x2, y2 = (int(v) for v in det.box_xyxy_px)
            if det.mask is not None:
                edge = np.zeros(rgb.shape[:2], np.uint8)
                edge.reshape(-1)[mask_indices(det.mask)] = 255
                contours, _ = cv2.findContours(edge, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
                cv2.drawContours(out, contours, -1, colour, 2)
            else:
                cv2.rectangle(out, (x1, y1), (x2, y2), colour, 1)
            cv2.putText(
                out, f"{det.confidence:.2f}", (x1, max(12, y1 - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.concatenate([rgb, out], axis=1)[:, :, ::-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("episodes", nargs="+", type=Path)
    parser.add_argument(
        "--png", type=Path, default=None, help="write each stop frame with its detections here"
    )
    args = parser.parse_args()
    store = MemoryStore()
    sim = LocalSimClient(SimSettings(), store)  # type: ignore[arg-type]
    detectors = {
        "detector": LocalDetectorClient.from_settings(DetectorSettings(), store),
        "ground truth": LocalDetectorClient.from_settings(
            DetectorSettings(backend=BackendKind.GROUND_TRUTH), store
        ),
    }
    config = MapperConfig()
    try:
        for folder in args.episodes:
            result = json.loads((folder / "result.json").read_text())
            trajectory = json.loads((folder / "trajectory.json").read_text())
            step = replay(sim, result, trajectory["actions"])
            depth = store.get_frame(step.frame_key, ["depth"])["depth"]
            meta = store.get_frame_meta(step.frame_key)
            camera, pose = Camera.model_validate(meta["camera"]), Pose.model_validate(meta["pose"])
            checks = trajectory.get("goal_checks") or [{}]
            print(
                f"== {result['episode_key']}: success {result['success']}, distance to goal "
                f"{result['dtg_m']:.2f} m, stop reason {result.get('stop_reason')}; last check: "
                f"{checks[-1].get('why', '-')}"
            )
            found = {name: client.detect(step.frame_key).detections for name, client in detectors.items()}
            for name, detections in found.items():
                goal = [d for d in detections if d.category == result["goal"]]
                if not goal:
                    print(f"   {name}: no {result['goal']} in the stop frame")
                for det in goal:
                    r = ranges_m(depth, det, pose, camera, config)
                    spread = " / ".join(f"{v:.2f}" for v in np.percentile(r, PERCENTILES)) if r.size else "-"
                    box = [round(v) for v in det.box_xyxy_px]
                    print(
                        f"   {name}: box {box} confidence {det.confidence:.2f}, {r.size} cells, range "
                        f"(min / p5 / p10 / p25 / p50) {spread} m"
                    )
            if args.png is not None:
                rgb = store.get_frame(step.frame_key, ["rgb"])["rgb"]
                draw(args.png / f"{folder.name}.png", rgb, found, result["goal"])
    finally:
        sim.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
