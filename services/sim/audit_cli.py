"""``objnav sim audit --scenes ...``: which goal instances can be seen from their success region."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from objnav.cli_errors import refused


def _scenes(args: argparse.Namespace) -> list[str]:
    from services.sim.gibson.cli import expand_scenes

    scenes = [f"procgen:{s}" for s in (args.seeds or [])] + expand_scenes(args.scenes)
    return list(dict.fromkeys(scenes))


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as out:
        out.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def summary(audits: list[Any]) -> dict[str, Any]:
    from services.sim.audit import OVERHANG_REPORT_M, SMALL_FRACTION

    instances = [i for a in audits for i in a.instances]
    standable = [i for i in instances if i.stand_cells > 0]
    frames = sum(a.frames for a in audits)
    leaks = sum(a.leak_frames for a in audits)
    by_category: dict[str, dict[str, int]] = {}
    for inst in standable:
        row = by_category.setdefault(inst.category, {"instances": 0, "never_visible": 0})
        row["instances"] += 1
        row["never_visible"] += int(inst.views > 0 and not inst.visible)
    return {
        "scenes": len(audits),
        "instances": len(instances),
        "instances_without_stand_cell": len(instances) - len(standable),
        "never_visible": sum(len(a.never_visible) for a in audits),
        "small": sum(1 for i in standable if i.visible and i.best_fraction < SMALL_FRACTION),
        f"overhang_over_{OVERHANG_REPORT_M:g}_m": sum(len(a.overhanging) for a in audits),
        "overhang_max_m": max((i.overhang_m for i in instances if i.overhang_m is not None), default=None),
        "frames": frames,
        "leak_frames": leaks,
        "leak_fraction": leaks / frames if frames else 0.0,
        "by_category": by_category,
    }


def audit(args: argparse.Namespace) -> int:
    from objnav.errors import ObjnavError
    from services.sim.audit import VIEWS_PER_INSTANCE, audit_scene, grids_of
    from services.sim.cli import _world

    try:
        scenes = _scenes(args)
    except ObjnavError as exc:
        return refused("objnav sim audit", exc)
    if not scenes:
        print("audit: give --scenes and/or --seeds", file=sys.stderr)
        return 2
    world = _world()
    audits, failed = [], []
    try:
        for scene_id in scenes:
            try:
                loaded = world.scene(scene_id)
                grids = grids_of(loaded.scene, loaded.nav)
                result = audit_scene(
                    scene_id,
                    loaded.scene.objects,
                    grids,
                    loaded.render,
                    world.camera,
                    VIEWS_PER_INSTANCE if args.views is None else args.views,
                )
            except ObjnavError as exc:
                failed.append(f"{scene_id}: {exc.code}: {exc.message}")
                print(f"audit: {scene_id}: {exc.code}: {exc.message}", file=sys.stderr)
                continue
            audits.append(result)
            if not args.json:
                _print_scene(result)
    finally:
        world.close()
    report = {
        "summary": summary(audits),
        "failed_scenes": failed,
        "warnings": [w for a in audits for w in a.warnings],
        "scenes": [a.to_json() for a in audits],
    }
    if args.out:
        _write_atomic(Path(args.out), json.dumps(report, indent=1))
    if args.json:
        print(json.dumps(report))
    else:
        print(json.dumps(report["summary"]))
    return 2 if failed and not audits else 0


def _print_scene(result: Any) -> None:
    hidden = ", ".join(
        f"{i.category} #{i.instance_id} ({i.x_m:.2f}, {i.y_m:.2f})" for i in result.never_visible
    )
    over = ", ".join(f"{i.category} #{i.instance_id} {i.overhang_m:.2f} m" for i in result.overhanging)
    print(
        f"{result.scene}: {len(result.instances)} goal instances, never visible {len(result.never_visible)}"
        f"{': ' + hidden if hidden else ''}; leak frames {result.leak_frames}/{result.frames}"
        f"{'; rendered past their goal channel: ' + over if over else ''}",
        flush=True,
    )
    for warning in result.warnings:
        print(f"  warning: {warning}", flush=True)


def _views(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
    return value


def register(sim_subparsers: Any) -> None:
    from services.sim.cli import _seed_range

    a = sim_subparsers.add_parser(
        "audit", help="visibility audit: goal instances never visible from their success region, and leaks"
    )
    a.add_argument("--scenes", default="", help="comma list of scene ids; gibson:* for every Gibson house")
    a.add_argument("--seeds", type=_seed_range, help="procedural house seeds A-B")
    # No default from services.sim.audit here: importing it loads scipy, trimesh and the sim core
    # into every objnav command (`objnav serve mapper` included: +65 MB resident per service).
    a.add_argument(
        "--views",
        type=_views,
        default=None,
        help="views per instance (default: 6; 0: render nothing, overhangs and stand cells only)",
    )
    a.add_argument("--json", action="store_true", help="print the whole report as JSON")
    a.add_argument("--out", help="also write the whole report (JSON) to this file")
    a.set_defaults(handler=audit)
