"""Gibson scenes from literal maps and real houses: walls, object instances, the protocol's rules."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from scipy import ndimage

from objnav.contracts.gibson import GIBSON_PROTOCOL, SEMEXP_CATEGORIES
from services.sim.core.agent import AgentState
from services.sim.core.episode import EpisodeState
from services.sim.core.render import NEAR_CLIP_M
from services.sim.gibson.build import OBJNAV_NAMES, WALL_HEIGHT_M, build_scene, padded_grids
from services.sim.gibson.housemap import HouseMap
from services.sim.gibson.importer import imported_houses, load_house
from services.sim.gibson.protocol import GibsonTask

H, W = 40, 80
CH = {name: i for i, name in enumerate(SEMEXP_CATEGORIES)}


def _house() -> HouseMap:
    nav = np.zeros((H, W), bool)
    nav[5:35, 5:65] = True
    objects = np.zeros((15, H, W), bool)
    objects[CH["bed"], 10:30, 62:80] = True  # at the floor's end
    objects[CH["chair"], 12:15, 20:23] = True  # two separate chairs ...
    objects[CH["chair"], 25:28, 40:43] = True
    objects[CH["couch"], 1:3, 10:14] = True  # ... one couch of two diagonal blobs (8-connected)
    objects[CH["couch"], 3:5, 14:18] = True
    objects[CH["dining-table"], 36:39, 30:40] = True
    objects[CH["vase"], 37:38, 33:34] = True  # on the table
    objects[CH["vase"], 37:38, 60:61] = True  # on nothing
    nav &= ~objects.any(axis=0)
    return HouseMap("Literal", 0, 0.0, (100, -200), nav, objects)


def _state(x: float, y: float, stopped: bool, start_m: float = 3.0, path_m: float = 4.0) -> EpisodeState:
    agent = AgentState(x, y, 0.0)
    return EpisodeState(
        "e", "gibson:Literal", "bed", 0, agent, agent, start_m, 1, path_m, 0, stopped, stopped
    )


def test_grid_and_goal_region_are_disk_dilations() -> None:
    house = _house()
    task = GibsonTask(padded_grids(house))
    nav = task.grids.navigable
    dist = ndimage.distance_transform_edt(~nav)
    assert np.array_equal(task.geodesic_grid, dist <= 2)
    bed = task.grids.objects[OBJNAV_NAMES.index("bed")]
    rows, cols = np.nonzero(bed)
    rr, cc = np.mgrid[: bed.shape[0], : bed.shape[1]]
    naive = np.zeros_like(bed)
    for r, c in zip(rows, cols, strict=True):
        naive |= (rr - r) ** 2 + (cc - c) ** 2 <= 20**2
    region, field = task.goal_field("bed")
    assert np.array_equal(region, naive)
    assert (field[region] == 0).all()
    assert np.isfinite(field[task.start_cells]).all()
    assert not task.goal_region("tv").any()


def test_success_inside_the_region_only_and_spl() -> None:
    task = GibsonTask(padded_grids(_house()))
    region, field = task.goal_field("bed")
    frame = task.navgrid.frame
    inside = np.argwhere(region & task.start_cells)[0]
    outside = np.argwhere(task.start_cells & ~region & np.isfinite(field))[0]
    xi, yi = frame.xy_of(*inside)
    xo, yo = frame.xy_of(*outside)
    m = task.metrics(_state(xi, yi, stopped=True), field, task.navgrid)
    assert m.success and m.distance_to_goal_m == 0.0 and m.spl == pytest.approx(3.0 / 4.0)
    assert not task.metrics(_state(xi, yi, stopped=False), field, task.navgrid).success
    far = task.metrics(_state(xo, yo, stopped=True), field, task.navgrid)
    assert not far.success and far.spl == 0.0 and far.distance_to_goal_m > 0.0
    assert task.protocol == GIBSON_PROTOCOL


def test_walls_stay_off_the_grid_and_objects() -> None:
    grids = padded_grids(_house())
    task = GibsonTask(grids)
    assert grids.walls.any()
    assert not (grids.walls & task.geodesic_grid).any()
    assert not (grids.walls & grids.objects.any(axis=0)).any()
    assert not (task.navgrid.navigable & grids.objects.any(axis=0)).any()  # the agent never enters furniture
    # wherever the agent stands, a wall's surface lies beyond the camera's near plane
    to_wall_m = (
        ndimage.distance_transform_edt(~grids.walls) * grids.frame.cell_size_m - grids.frame.cell_size_m / 2
    )
    assert to_wall_m[task.navgrid.navigable].min() > NEAR_CLIP_M
    assert (grids.floor | ~grids.walls).all()  # a wall stands on the floor


def test_one_instance_per_connected_footprint() -> None:
    scene = build_scene(_house())
    assert scene.categories() == {"bed": 1, "chair": 2, "couch": 1, "dining table": 1, "vase": 2}
    assert [o.instance_id for o in scene.objects] == list(range(1, len(scene.objects) + 1))
    grids = padded_grids(_house())
    for obj in scene.objects:
        row, col = grids.frame.cell_of(*obj.box.center_xy)
        channel = OBJNAV_NAMES.index(obj.category)
        assert grids.objects[channel][row - 1 : row + 2, col - 1 : col + 2].any(), obj.category
        assert obj.parts
    vases = sorted(scene.instances_of("vase"), key=lambda o: o.box.center_xy[0])
    table = scene.instances_of("dining table")[0]
    assert vases[0].box.base_z_m == pytest.approx(table.box.top_z_m)  # stands on the table
    assert vases[1].box.base_z_m == pytest.approx(0.75)  # on a plain support
    bed = scene.instances_of("bed")[0]
    assert {round(bed.box.size_m[0], 2), round(bed.box.size_m[1], 2)} == {0.9, 1.0}
    # the bed's front (+y) faces the floor, which lies towards -x of it
    assert -math.sin(bed.box.yaw_rad) < -0.9
    top = max(float(p.mesh.vertices[:, 2].max()) for p in scene.structure)
    assert top == pytest.approx(WALL_HEIGHT_M + 0.05)


def test_real_house_instances_match_components(gibson_scene_dir: Path) -> None:
    house = load_house(gibson_scene_dir, "Allensville")
    scene = build_scene(house)
    expected = {}
    for i, name in enumerate(OBJNAV_NAMES):
        _, count = ndimage.label(house.objects_map[i], structure=np.ones((3, 3)))
        if count:
            expected[name] = count
    assert scene.categories() == expected
    assert scene.scene_id == "gibson:Allensville" and not scene.rooms
    x0, y0, x1, y1 = scene.bounds_xy()
    assert x0 >= house.min_x_m - 1.0 and x1 <= house.min_x_m + house.shape[1] * 0.05 + 1.0
    assert y0 >= house.min_y_m - 1.0 and y1 <= house.min_y_m + house.shape[0] * 0.05 + 1.0


def test_every_training_house_keeps_the_agent_off_walls_and_furniture(gibson_scene_dir: Path) -> None:

    for house in imported_houses(gibson_scene_dir):
        grids = padded_grids(load_house(gibson_scene_dir, house))
        task = GibsonTask(grids)
        cs = grids.frame.cell_size_m
        to_wall_m = ndimage.distance_transform_edt(~grids.walls) * cs - cs / 2
        assert to_wall_m[task.navgrid.navigable].min() > NEAR_CLIP_M, house
        assert not (task.navgrid.navigable & grids.objects.any(axis=0)).any(), house
        assert task.start_cells.sum() > 0.95 * grids.navigable.sum(), house  # starts: nearly all of channel 0


def _wall_free_way(grids: object, mask: np.ndarray, steps: int) -> bool:
    """Whether cells free of walls lead from ``mask`` to the navigable floor within ``steps``."""
    free, grown = ~grids.walls, mask.copy()  # type: ignore[attr-defined]
    for _ in range(steps):
        grown = ndimage.binary_dilation(grown) & free
        if (grown & grids.navigable).any():  # type: ignore[attr-defined]
            return True
    return False


def test_an_object_set_back_from_the_floor_is_not_walled_in() -> None:
    nav = np.zeros((H, W), bool)
    nav[5:35, 5:50] = True
    objects = np.zeros((15, H, W), bool)
    objects[CH["potted plant"], 18:21, 60:63] = True  # 10 cells (0.5 m) beyond the floor's end
    house = HouseMap("Setback", 0, 0.0, (100, -200), nav, objects)
    grids = padded_grids(house)
    plant = grids.objects[CH["potted plant"]]
    assert _wall_free_way(grids, plant, steps=int((0.5 + 0.3) / 0.05))
    rows, cols = np.nonzero(plant)
    behind = grids.walls[rows.min() : rows.max() + 1, cols.max() + 3 : cols.max() + 8]
    assert behind.all()  # the wall behind it, farther from the floor, stays


def test_every_goal_instance_near_the_floor_can_be_seen_from_it(gibson_scene_dir: Path) -> None:
    goal_channels = [OBJNAV_NAMES.index(c) for c in ("chair", "couch", "potted plant", "bed", "toilet", "tv")]
    checked = 0
    for house in imported_houses(gibson_scene_dir):
        grids = padded_grids(load_house(gibson_scene_dir, house))
        cs = grids.frame.cell_size_m
        to_floor_m = ndimage.distance_transform_edt(~grids.navigable) * cs
        for channel in goal_channels:
            labels, count = ndimage.label(grids.objects[channel], structure=np.ones((3, 3)))
            for index in range(1, count + 1):
                mask = labels == index
                gap = float(to_floor_m[mask].min())
                if gap > 1.0:  # no success region on the floor for it either
                    continue
                checked += 1
                assert _wall_free_way(grids, mask, int((gap + 0.3) / cs) + 2), (house, OBJNAV_NAMES[channel])
    assert checked > 350


def test_a_thin_partition_is_walled_only_when_asked_and_never_blocks_a_start() -> None:
    nav = np.zeros((H, W), bool)
    nav[5:35, 5:38] = True  # two rooms 4 cells (0.2 m) apart: too thin for the band's setbacks
    nav[5:35, 42:75] = True
    house = HouseMap("Thin", 0, 0.0, (100, -200), nav, np.zeros((15, H, W), bool))
    pad = (padded_grids(house).walls.shape[1] - W) // 2
    gap = np.s_[5 + pad : 35 + pad, 38 + pad : 42 + pad]
    open_grids = padded_grids(house)
    assert not (open_grids.walls[gap] | open_grids.partitions[gap]).any()
    closed = padded_grids(house, close_partitions=True)
    assert closed.partitions[gap].any(axis=1).all()  # a wall along the whole gap
    task_open, task_closed = GibsonTask(open_grids), GibsonTask(closed)
    assert not (task_closed.motion_grid & closed.partitions).any()
    assert (task_closed.start_cells == task_open.start_cells).all()  # every start stays valid


@pytest.mark.parametrize(("setback_m", "free_cells"), [(0.10, 9), (0.18, 11)])
def test_the_wall_setback_sets_how_wide_a_corridor_stands_between_its_walls(
    setback_m: float, free_cells: int
) -> None:
    nav = np.zeros((H, W), bool)
    nav[18:23, 5:75] = True  # a corridor 5 cells (0.25 m) wide: SemExp's eroded navigable strip
    house = HouseMap("Corridor", 0, 0.0, (100, -200), nav, np.zeros((15, H, W), bool))
    grids = padded_grids(house, wall_setback_m=setback_m)
    pad = (grids.walls.shape[1] - W) // 2
    across = grids.walls[:, 40 + pad]  # one column across the corridor
    rows = np.flatnonzero(across)
    inside = rows[(rows > 20 + pad - 12) & (rows < 20 + pad + 12)]
    above, below = inside[inside < 20 + pad], inside[inside > 20 + pad]
    assert below.min() - above.max() - 1 == free_cells  # wall-free cells between the two walls
    task = GibsonTask(grids)
    assert task.motion_grid[20 + pad, 40 + pad]  # the agent still walks the corridor's middle


def test_the_wall_setback_setting_is_bounded() -> None:
    from pydantic import ValidationError

    from services.sim.gibson.settings import GibsonSettings
    from services.sim.gibson.walls import WALL_SETBACK_M

    # the setting's default is a literal (settings must not import walls.py's scipy): the same value
    assert GibsonSettings().wall_setback_m == WALL_SETBACK_M
    assert GibsonSettings(wall_setback_m=0.18).wall_setback_m == 0.18
    with pytest.raises(ValidationError):
        GibsonSettings(wall_setback_m=0.01)


def test_walls_of_many_pieces_are_one_mesh_of_exactly_their_prisms() -> None:
    """Extruding every wall piece in one call gives each piece's own prism: the same volume and
    triangles as one mesh per piece, nothing joined across pieces (a house has hundreds)."""
    import trimesh
    from shapely.geometry import Polygon
    from shapely.geometry import box as shapely_box

    from services.sim.gibson.build import _extrude

    pieces = [
        shapely_box(0.0, 0.0, 1.0, 0.1),
        shapely_box(1.0, 0.0, 1.1, 2.0),  # touches the first: still its own prism
        Polygon([(3, 0), (4, 0), (4, 1), (3.5, 0.4), (3, 1)]),  # concave
        shapely_box(5.0, 0.0, 7.0, 2.0).difference(shapely_box(5.5, 0.5, 6.5, 1.5)),  # a hole
    ]
    merged = _extrude(pieces, 0.2, 2.5)
    alone = [trimesh.creation.extrude_polygon(p, 2.5) for p in pieces]
    assert len(merged.faces) == sum(len(m.faces) for m in alone)
    assert merged.volume == pytest.approx(sum(m.volume for m in alone)) == pytest.approx(
        2.5 * sum(p.area for p in pieces)
    )
    assert merged.bounds[:, 2].tolist() == pytest.approx([0.2, 2.7])
    lift = np.array([0.0, 0.0, 0.2])

    def triangles(mesh: trimesh.Trimesh, dz: npt.NDArray[np.float64] = lift * 0) -> list[tuple[float, ...]]:
        return sorted(tuple(np.round(np.asarray(t) + dz, 6).ravel()) for t in mesh.triangles)

    assert triangles(merged) == sorted(t for m in alone for t in triangles(m, lift))
