"""Scorer contexts from frames of the simulator's validation houses, as a detector reports them.

For each house (default ``procgen:100020`` .. ``procgen:100039``: validation seeds, none of the
houses the detector was evaluated on, 100000-100015, nor those of the navigation evaluation,
100000-100011) and each room of it:

1. **Frames**: 1 or 2 navigable poses inside the room (the navigable cell nearest the room's
   centre; rooms of at least 12 m2 also get a seeded second one at least 1.5 m from it), and
   from each pose 8 level headings 45 degrees apart (the camera's 79 degree field of view
   covers the full turn): what an agent standing there and turning around would see,
   doorways and the next room included.
2. **Detections**: the shipped detector in process (``yolo`` backend, the default
   :class:`~services.detector.settings.DetectorSettings`: ``weights/yolov8n-objnav.pt``, 320 px,
   confidence 0.25), or the ``ground-truth`` backend (boxes of the visible instances, from the
   semantic mask) for comparison.
3. **Contexts** (:func:`room_contexts`): for each goal category ``g`` the room holds (simulator
   ground truth: objects whose ``room_index`` is the room), the room's description built the way
   the scorer builds a frontier's (:func:`services.scorer.core.descriptions.describe`: frequency
   order, 12 objects at most) with ``g`` left out (the agent has not seen the goal yet: that is
   when the scorer matters), expected goal ``g``; the other goals the room holds are ``also``
   (reasonable answers, and not counted as negatives of those goals). ``kind``: ``clear`` when
   the room holds one goal category, ``ambiguous`` when it holds several, ``empty`` when nothing
   is left to describe. A room that holds no goal category gives one ``no-goal`` context
   (``expected: null``): it is not in top-1 or P(expected), and the benchmark reports it apart,
   as an extra negative of every goal.

The contexts are written in the schema of ``benchmarks/data/scorer/rooms.json`` (``labels``,
``contexts``: ``id, objects, expected, also, kind, note``) plus ``config``, ``rooms`` (each room's
per-frame detections and goals) and ``summary``, to
``benchmarks/data/scorer/sim_contexts_<backend>.json``. A later run reuses that file when its
``config`` matches (seeds, poses, detector weights digest and settings), unless ``--rebuild``.

    .venv/bin/python benchmarks/scorer_sim_contexts.py [--seeds 100020-100039]
        [--detector yolo|ground-truth|both] [--out-dir DIR] [--rebuild]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from objnav.contracts.common import GOAL_CATEGORIES  # noqa: E402
from services.scorer.core.room_contexts import (  # noqa: E402
    contexts_of,
    summarize,
)

CONTEXTS_VERSION = 1
"""Bump when the poses, headings or context rules change: cached files of another version are rebuilt."""
DEFAULT_SEEDS = range(100_020, 100_040)
HEADINGS = 8
ROOM_MARGIN_M = 0.3
"""Poses stand at least this far inside the room's rectangle (walls are half a wall thick)."""
SECOND_POSE_MIN_AREA_M2 = 12.0
SECOND_POSE_MIN_DISTANCE_M = 1.5
DATA_DIR = ROOT / "benchmarks" / "data" / "scorer"
DETECTORS = ("yolo", "ground-truth")


def default_path(detector: str) -> Path:
    return DATA_DIR / f"sim_contexts_{detector}.json"


# -- rendering and detecting (needs the simulator and the detector) ------------------------------


def room_poses(scene: Any, nav: Any, room: Any, seed: int) -> list[Any]:
    """The agent states of one room: 1-2 navigable positions x ``HEADINGS`` level headings."""
    import numpy as np

    from services.sim.core.agent import AgentState

    cells = np.argwhere(nav.navigable)
    if len(cells) == 0:
        return []
    f = nav.frame
    xy = np.stack(
        [f.x_min_m + (cells[:, 1] + 0.5) * f.cell_size_m, f.y_max_m - (cells[:, 0] + 0.5) * f.cell_size_m],
        axis=1,
    )
    poly = np.asarray(room.polygon_xy)
    lo, hi = poly.min(axis=0) + ROOM_MARGIN_M, poly.max(axis=0) - ROOM_MARGIN_M
    inside = xy[((xy >= lo) & (xy <= hi)).all(axis=1)]
    if len(inside) == 0:
        return []
    rng = np.random.default_rng([seed, room.index, 0x5C0E])
    first = inside[int(np.argmin(np.hypot(*(inside - poly.mean(axis=0)).T)))]
    positions = [first]
    if room.area_m2 >= SECOND_POSE_MIN_AREA_M2:
        far = inside[np.hypot(*(inside - first).T) >= SECOND_POSE_MIN_DISTANCE_M]
        if len(far):
            positions.append(far[int(rng.integers(len(far)))])
    states = []
    for x, y in positions:
        offset = float(rng.uniform(0, 2 * math.pi / HEADINGS))
        states += [
            AgentState(float(x), float(y), offset + k * 2 * math.pi / HEADINGS, 0.0) for k in range(HEADINGS)
        ]
    return states


def detector_config(detector: str) -> dict[str, Any]:
    from services.detector.settings import DetectorSettings

    s = DetectorSettings(backend=detector)
    if detector == "ground-truth":
        return {"backend": detector, "min_pixels": s.ground_truth_min_pixels}
    digest = hashlib.sha256(Path(s.weights).read_bytes()).hexdigest()[:12]
    return {
        "backend": detector,
        "weights": Path(s.weights).name,
        "weights_sha256": digest,
        "confidence": s.confidence_threshold,
        "image_size_px": s.image_size_px,
        "iou": s.iou_threshold,
    }


def build_config(seeds: Sequence[int], detector: str) -> dict[str, Any]:
    return {
        "version": CONTEXTS_VERSION,
        "seeds": [seeds[0], seeds[-1]]
        if list(seeds) == list(range(seeds[0], seeds[-1] + 1))
        else list(seeds),
        "headings": HEADINGS,
        "room_margin_m": ROOM_MARGIN_M,
        "second_pose": [SECOND_POSE_MIN_AREA_M2, SECOND_POSE_MIN_DISTANCE_M],
        "detector": detector_config(detector),
    }


def render_and_detect(
    seeds: Iterable[int], detectors: Sequence[str], log: Any = print
) -> dict[str, list[dict[str, Any]]]:
    """Every room of every house, per detector: its frames' detections and the goals it holds.

    Each frame is rendered once and given to every detector."""
    import numpy as np

    from services.detector.backends import make_backend
    from services.detector.core.backend import FrameData
    from services.detector.settings import DetectorSettings
    from services.sim.settings import SimSettings
    from services.sim.world import World

    backends = {d: make_backend(DetectorSettings(backend=d)) for d in detectors}
    for backend in backends.values():
        backend.load()
    world = World(SimSettings(scene_cache_size=1))
    rooms: dict[str, list[dict[str, Any]]] = {d: [] for d in detectors}
    try:
        for seed in seeds:
            began = time.perf_counter()
            scene_id = f"procgen:{seed}"
            loaded = world.scene(scene_id)
            scene, nav = loaded.scene, loaded.nav
            by_id = {o.instance_id: o.category for o in scene.objects}
            frames = 0
            for room in scene.rooms:
                held = {o.category for o in scene.objects if o.room_index == room.index}
                batch = []
                for state in room_poses(scene, nav, room, seed):
                    obs = loaded.render(state)
                    visible = np.flatnonzero(np.bincount(obs.semantic.ravel())).tolist()
                    meta = {"instance_categories": {str(i): by_id[i] for i in visible if i in by_id}}
                    batch.append(FrameData(rgb=obs.rgb, semantic=obs.semantic, meta=meta))
                frames += len(batch)
                for name, backend in backends.items():
                    detections = backend.detect_batch(batch) if batch else []
                    rooms[name].append(
                        {
                            "id": f"{scene_id}/room{room.index}",
                            "scene": scene_id,
                            "room_index": room.index,
                            "kind": room.kind,
                            "area_m2": round(room.area_m2, 2),
                            "goals": [g for g in GOAL_CATEGORIES if g in held],
                            "categories": sorted(held),
                            "frames": [
                                [[d.category, round(d.confidence, 4)] for d in dets] for dets in detections
                            ],
                        }
                    )
            log(f"{scene_id}: {len(scene.rooms)} rooms, {frames} frames, {time.perf_counter() - began:.1f} s")
    finally:
        world.close()
    return rooms


def load_or_build(
    seeds: Sequence[int] = DEFAULT_SEEDS,
    detectors: Sequence[str] = ("yolo",),
    rebuild: bool = False,
    paths: dict[str, Path] | None = None,
    log: Any = print,
) -> dict[str, dict[str, Any]]:
    """The contexts file of each detector for these seeds: read when its config matches, else built
    (the missing ones from one rendering pass)."""
    paths = {d: (paths or {}).get(d) or default_path(d) for d in detectors}
    configs = {d: build_config(list(seeds), d) for d in detectors}
    out: dict[str, dict[str, Any]] = {}
    for d in detectors:
        if paths[d].exists() and not rebuild:
            data: dict[str, Any] = json.loads(paths[d].read_text())
            if data.get("config") == configs[d]:
                out[d] = data
                continue
            log(f"{paths[d]}: built with another config; rebuilding")
    missing = [d for d in detectors if d not in out]
    if not missing:
        return out
    began = time.perf_counter()
    built = render_and_detect(seeds, missing, log)
    build_s = round(time.perf_counter() - began, 1)
    labels = list(GOAL_CATEGORIES)
    for d in missing:
        contexts = contexts_of(built[d], labels)
        out[d] = {
            "about": (
                "Contexts built from frames of the simulator's validation houses "
                f"(benchmarks/scorer_sim_contexts.py): per room, 1-2 navigable poses x {HEADINGS} level "
                f"headings, objects as the {d} detector reports them, described as the scorer describes a "
                "frontier; one context per goal category the room holds, with that goal left out "
                "(expected), the room's other goals in 'also'; kind clear (the room holds one goal "
                "category), ambiguous (several), empty (nothing left to describe), no-goal (the room "
                "holds none: expected null)."
            ),
            "labels": labels,
            "config": configs[d],
            "build_s": build_s,
            "summary": summarize(contexts, built[d]),
            "contexts": contexts,
            "rooms": built[d],
        }
        write_json(paths[d], out[d])
        log(f"wrote {paths[d]}")
    return out


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Atomically; one line per context and per room, so that a rebuild diffs readably."""
    parts = []
    for key, value in data.items():
        if key in ("contexts", "rooms"):
            items = ",\n".join(f"  {json.dumps(item)}" for item in value)
            parts.append(f" {json.dumps(key)}: [\n{items}\n ]")
        else:
            parts.append(f" {json.dumps(key)}: {json.dumps(value)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text("{\n" + ",\n".join(parts) + "\n}\n")
    tmp.replace(path)


def parse_seeds(text: str) -> list[int]:
    """``100020-100039`` or ``100020,100021``."""
    if "-" in text:
        a, b = (int(v) for v in text.split("-", 1))
        return list(range(a, b + 1))
    return [int(v) for v in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=parse_seeds, default=list(DEFAULT_SEEDS))
    parser.add_argument(
        "--detector", choices=(*DETECTORS, "both"), default="both", help="which detector's contexts"
    )
    parser.add_argument("--out-dir", type=Path, default=DATA_DIR)
    parser.add_argument("--rebuild", action="store_true", help="render again even if a cached file matches")
    args = parser.parse_args()
    detectors = DETECTORS if args.detector == "both" else (args.detector,)
    paths = {d: args.out_dir / default_path(d).name for d in detectors}
    for d, data in load_or_build(args.seeds, detectors, args.rebuild, paths).items():
        print(d, json.dumps(data["summary"]))


if __name__ == "__main__":
    main()
