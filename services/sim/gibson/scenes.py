"""``gibson:<House>[/<floor>]`` -> a scene with the Gibson protocol as its task."""

from __future__ import annotations

from objnav.contracts.gibson import parse_scene_id
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.scene import Scene
from services.sim.gibson.build import build_scene, padded_grids
from services.sim.gibson.importer import ensure_house
from services.sim.gibson.protocol import GibsonTask
from services.sim.gibson.settings import GibsonSettings, get_gibson_settings


def load_gibson_scene(scene_id: str, settings: GibsonSettings | None = None) -> Scene:
    """Build the scene of a Gibson house floor, importing the data folder on first use."""
    settings = settings or get_gibson_settings()
    try:
        house, floor = parse_scene_id(scene_id)
    except ValueError as exc:
        raise ObjnavError(SimError.UNKNOWN_SCENE, str(exc), scene=scene_id) from None
    house_map = ensure_house(settings.data, settings.scene_dir, house, floor)
    grids = padded_grids(house_map, settings.close_partitions, settings.wall_setback_m)
    scene = build_scene(house_map, grids)
    scene.task = GibsonTask(grids)
    return scene
