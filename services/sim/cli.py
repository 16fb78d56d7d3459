"""``objnav sim render`` (look at a house) and ``objnav sim dataset`` (YOLO training data)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

PREVIEW_HEADINGS = 6


def _seed_range(text: str) -> range:
    lo, _, hi = text.partition("-")
    try:
        start, stop = int(lo), int(hi or lo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A-B (e.g. 0-99), got {text!r}") from None
    if start < 0 or stop < start:
        raise argparse.ArgumentTypeError(f"expected 0 <= A <= B, got {text!r}")
    return range(start, stop + 1)


def _world() -> Any:
    from services.sim.settings import SimSettings
    from services.sim.world import World

    return World(SimSettings())


def _colour_depth(depth_m: Any, max_m: float) -> Any:
    import cv2
    import numpy as np

    img = cv2.applyColorMap((np.clip(depth_m / max_m, 0, 1) * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    img[depth_m == 0] = 0
    return img


def _colour_ids(ids: Any) -> Any:
    import numpy as np

    rng = np.random.default_rng(7)
    lut = rng.integers(40, 255, size=(int(ids.max()) + 1, 3), dtype=np.uint8)
    lut[0] = 0
    return lut[ids]


def _preview_poses(scene: Any, nav: Any) -> list[tuple[str, Any]]:
    """Per room: from the two navigable spots farthest from its centre, look at the centre."""
    import numpy as np

    from services.sim.core.agent import AgentState

    cells = np.argwhere(nav.navigable)
    xy = np.array([nav.frame.xy_of(r, c) for r, c in cells])
    views = []
    for room in scene.rooms:
        poly = np.asarray(room.polygon_xy)
        lo, hi = poly.min(axis=0) + 0.3, poly.max(axis=0) - 0.3
        inside = np.flatnonzero(((xy >= lo) & (xy <= hi)).all(axis=1))
        if inside.size == 0:
            continue
        centre = poly.mean(axis=0)
        far = inside[np.argsort(-np.hypot(*(xy[inside] - centre).T))]
        picked: list[Any] = []
        for i in far:
            if all(np.hypot(*(xy[i] - xy[j])) > 1.5 for j in picked):
                picked.append(i)
            if len(picked) == 2:
                break
        for i in picked:
            x, y = xy[i]
            yaw = math.atan2(centre[1] - y, centre[0] - x)
            views.append((room.kind, AgentState(float(x), float(y), yaw, -math.pi / 12)))
    return views


def render(args: argparse.Namespace) -> int:
    import cv2

    from services.sim.core.topdown import draw_topdown

    world = _world()
    try:
        loaded = world.scene(args.scene)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        scene, nav = loaded.scene, loaded.nav
        views = _preview_poses(scene, nav)
        if not scene.rooms:  # e.g. gibson:<House>: no room labels, look at the objects instead
            from services.sim.gibson.views import object_views

            views = object_views(scene, nav)
        for i, (kind, state) in enumerate(views[: args.max_views]):
            obs = loaded.render(state)
            stem = f"view{i:02d}-{kind.replace(' ', '_')}"
            cv2.imwrite(str(out / f"{stem}-rgb.png"), obs.rgb[:, :, ::-1])
            cv2.imwrite(str(out / f"{stem}-depth.png"), _colour_depth(obs.depth_m, world.camera.max_depth_m))
            cv2.imwrite(str(out / f"{stem}-semantic.png"), _colour_ids(obs.semantic))
        cv2.imwrite(str(out / "topdown.png"), draw_topdown(scene, nav))
        (out / "scene.json").write_text(world.scene_info(args.scene).model_dump_json(indent=2))
        print(
            f"{args.scene}: {len(views[: args.max_views])} views, {len(scene.objects)} objects, "
            f"{nav.navigable_area_m2():.0f} m2 navigable, renderer {world.backend.value} -> {out}"
        )
    finally:
        world.close()
    return 0


def _val_count(n_houses: int, fraction: float) -> int:
    """Houses held out for val: at least one of several when ``fraction`` > 0, none when it is 0
    (a folder of validation houses only, evaluated whole)."""
    if fraction <= 0 or n_houses <= 1:
        return 0
    return max(1, round(n_houses * fraction))


RENDER_ATTEMPTS = 3


def _render_retrying(loaded: Any, state: Any, attempts: int = RENDER_ATTEMPTS) -> Any:
    """One frame; a renderer that timed out or died (it restarts on the next call) gets
    ``attempts`` tries, so that one slow frame on a loaded machine does not lose a house."""
    from objnav.contracts.sim import SimError
    from objnav.errors import ObjnavError

    for attempt in range(attempts):
        try:
            return loaded.render(state)
        except ObjnavError as exc:
            if exc.code not in (SimError.RENDER_TIMEOUT, SimError.RENDERER_UNAVAILABLE):
                raise
            if attempt == attempts - 1:
                raise
            print(f"render failed ({exc.code}: {exc.message}); retrying", flush=True)
    raise AssertionError("unreachable")


def dataset(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from services.sim.core.dataset import CLASS_NAMES, boxes_from_mask, sample_poses
    from services.sim.core.episode import stable_seed
    from services.sim.gibson.cli import expand_scenes

    out = Path(args.out)
    seeds = list(args.seeds or [])
    n_val = _val_count(len(seeds), args.val_fraction)
    val_seeds = set(seeds[len(seeds) - n_val :])
    # other scenes (e.g. gibson:<House>): their own val share, file names prefixed by the scene
    scenes = expand_scenes(args.scenes)
    n_val_scenes = _val_count(len(scenes), args.val_fraction)
    val_scenes = set(scenes[len(scenes) - n_val_scenes :])
    jobs = [(f"procgen:{s}", f"procgen{s:06d}", [s, 0xDA7A], s in val_seeds) for s in seeds] + [
        (sc, sc.replace(":", "_").replace("/", "_"), stable_seed(sc, 0xDA7A), sc in val_scenes)
        for sc in scenes
    ]
    frames_by_kind: dict[str, int] = {}
    if not jobs:
        raise SystemExit("objnav sim dataset: give --seeds and/or --scenes")
    for split in ("train", "val"):
        (out / "images" / split).mkdir(parents=True, exist_ok=True)
        (out / "labels" / split).mkdir(parents=True, exist_ok=True)
    world = _world()
    counts = np.zeros(len(CLASS_NAMES), int)
    frames = 0
    try:
        for scene_id, prefix, rng_seed, is_val in jobs:
            loaded = world.scene(scene_id)
            split = "val" if is_val else "train"
            rng = np.random.default_rng(rng_seed)
            for j, state in enumerate(sample_poses(loaded.scene, loaded.nav, args.frames, rng)):
                obs = _render_retrying(loaded, state)
                boxes = boxes_from_mask(obs.semantic, loaded.scene, state, world.camera)
                stem = f"{prefix}_{j:04d}"
                cv2.imwrite(
                    str(out / "images" / split / f"{stem}.jpg"),
                    obs.rgb[:, :, ::-1],
                    [cv2.IMWRITE_JPEG_QUALITY, 95],
                )
                if args.task == "segment":
                    outlines = [b.yolo_segment_line(obs.semantic) for b in boxes]
                    lines = [line for line in outlines if line is not None]
                    boxes = [b for b, line in zip(boxes, outlines, strict=True) if line is not None]
                else:
                    lines = [b.yolo_line(world.camera.width_px, world.camera.height_px) for b in boxes]
                (out / "labels" / split / f"{stem}.txt").write_text("".join(f"{x}\n" for x in lines))
                for b in boxes:
                    counts[b.class_id] += 1
                frames += 1
                kind = scene_id.split(":", 1)[0]
                frames_by_kind[kind] = frames_by_kind.get(kind, 0) + 1
            print(f"{scene_id}: {args.frames} frames ({split})", flush=True)
    finally:
        world.close()
    names = "\n".join(f"  {i}: {name}" for i, name in enumerate(CLASS_NAMES))
    val = "images/val" if val_seeds or val_scenes else "images/train"
    houses = (f"seeds {seeds[0]}-{seeds[-1]} " if seeds else "") + (
        f"scenes {','.join(scenes)}" if scenes else ""
    )
    (out / "data.yaml").write_text(
        f"# objnav sim dataset ({args.task}): {houses.strip()}, {args.frames} frames per house\n"
        f"path: {out.resolve()}\ntrain: images/train\nval: {val}\nnc: {len(CLASS_NAMES)}\nnames:\n{names}\n"
    )
    summary = {
        "frames": frames,
        "task": args.task,
        "val_seeds": sorted(val_seeds),
        "val_scenes": sorted(val_scenes),
        "frames_by_kind": frames_by_kind,
        "boxes": dict(zip(CLASS_NAMES, counts.tolist(), strict=True)),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))
    return 0


def register(subparsers: Any) -> None:
    sim = subparsers.add_parser("sim", help="the simulator: look at houses, make training data")
    sub = sim.add_subparsers(dest="sim_command", required=True)
    r = sub.add_parser(
        "render", help="RGB, depth and semantic images from a few poses, plus the top-down map"
    )
    r.add_argument("--scene", default="procgen:42", help="procgen:<seed> or file:<name>")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--max-views", type=int, default=24)
    r.set_defaults(handler=render)
    d = sub.add_parser("dataset", help="YOLO-format labelled frames (images/, labels/, data.yaml)")
    d.add_argument("--seeds", type=_seed_range, help="house seeds A-B, e.g. 0-199")
    d.add_argument(
        "--scenes",
        default="",
        help="more scenes, comma-separated (e.g. gibson:Allensville,gibson:Cosmos; gibson:* for all)",
    )
    d.add_argument("--frames", type=int, default=50, help="frames per house")
    d.add_argument(
        "--val-fraction", type=float, default=0.1,
        help="share of houses (the last seeds) for val; 0: none (val = train)",
    )
    d.add_argument(
        "--task",
        choices=("detect", "segment"),
        default="detect",
        help="labels: boxes (detect) or the outline of each instance's visible pixels (segment, "
        "YOLO's polygon format); the same frames and instances either way",
    )
    d.add_argument("--out", required=True)
    d.set_defaults(handler=dataset)
    from services.sim.gibson.cli import register as register_gibson  # objnav sim import-gibson

    register_gibson(sub)
    from services.sim.audit_cli import register as register_audit  # objnav sim audit

    register_audit(sub)
