"""``objnav sim import-gibson FILE --out DIR``: SemExp maps -> objnav's own house files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from objnav.cli_errors import refused


def import_gibson(args: argparse.Namespace) -> int:
    from objnav.errors import ObjnavError
    from services.sim.gibson.importer import import_info
    from services.sim.gibson.settings import get_gibson_settings

    out = Path(args.out) if args.out else get_gibson_settings().scene_dir
    try:
        scenes = import_info(Path(args.file), out)
    except ObjnavError as exc:
        return refused("objnav sim import-gibson", exc)
    print(json.dumps({"out": str(out), "scenes": scenes}))
    return 0


def gibson_episodes(args: argparse.Namespace) -> int:
    from objnav.errors import ObjnavError
    from services.sim.gibson.episodes import generate_episodes, write_habitat_episodes

    try:
        scenes = expand_scenes(args.scenes)
        episodes = generate_episodes(scenes, args.seed, args.per_house)
        write_habitat_episodes(Path(args.out), episodes)
    except ObjnavError as exc:
        return refused("objnav sim gibson-episodes", exc)
    goals: dict[str, int] = {}
    for episode in episodes:
        goals[episode.goal] = goals.get(episode.goal, 0) + 1
    print(json.dumps({"out": args.out, "scenes": len(scenes), "episodes": len(episodes), "goals": goals}))
    return 0


def register(sim_subparsers: Any) -> None:
    """Add the Gibson commands to ``objnav sim``."""
    g = sim_subparsers.add_parser(
        "import-gibson", help="import a SemExp *_info.pbz2 file (safe unpickler) as gibson:<House> scenes"
    )
    g.add_argument("file", help="SemExp top-down semantic maps, e.g. train_info.pbz2")
    g.add_argument("--out", help="scene folder (default: OBJNAV_SIM_GIBSON_SCENE_DIR)")
    g.set_defaults(handler=import_gibson)
    e = sim_subparsers.add_parser(
        "gibson-episodes",
        help="generate Gibson-protocol episodes (PROVENANCE.md rule) into a Habitat ObjectNav file",
    )
    e.add_argument("--scenes", default="gibson:*", help="comma list of gibson:<House>; gibson:* for all")
    e.add_argument("--per-house", type=int, default=5, help="episodes per scene")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", required=True, help="episode file (.json.gz or .json)")
    e.set_defaults(handler=gibson_episodes)


def expand_scenes(text: str) -> list[str]:
    """Comma-separated scene ids; ``gibson:*`` stands for every house of the data folder."""
    out: list[str] = []
    for item in (part.strip() for part in text.split(",")):
        if item == "gibson:*":
            from services.sim.gibson.importer import all_scene_ids
            from services.sim.gibson.settings import get_gibson_settings

            settings = get_gibson_settings()
            out += all_scene_ids(settings.data, settings.scene_dir)
        elif item:
            out.append(item)
    return out
