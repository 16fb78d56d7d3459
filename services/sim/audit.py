"""Visibility audit of a scene's goal instances (no HTTP, no Redis).

For every instance of a goal category, the agent stands on up to :data:`VIEWS_PER_INSTANCE`
cells spread over the instance's success region (cells the agent can stand on within the
protocol's success distance of the instance), looks at the instance, and the audit records the
share of the frame the instance covers (from the renderer's instance ids). An instance whose best
share stays under :data:`VISIBLE_FRACTION` is *never visible*: no policy can find it by looking.

Every frame is also checked for **leaks**: an instance seen through more than
:data:`LEAK_DEPTH_M` of cells that are neither free floor nor an object's footprint, i.e.
through a wall (a partition with a hole lets agents see, and then walk towards, goals in the
next room).

Where the scene's task defines goals by a category channel (Gibson: the success region is the
channel dilated by the success distance), each instance also gets its **overhang**: how far its
rendered footprint reaches past the channel's cells. An agent that stops at the success distance
from what it sees stops outside the region by as much: an object rendered as its cells'
minimum-area rectangle covers cells the channel does not hold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from objnav.contracts.common import GOAL_CATEGORIES, TILT_ANGLE_DEG, Camera
from objnav.grids import BoolGrid
from services.sim.core.agent import AgentState
from services.sim.core.navgrid import GridFrame, NavGrid
from services.sim.core.render import Observation
from services.sim.core.scene import Scene, SceneObject

VIEWS_PER_INSTANCE = 6
VISIBLE_FRACTION = 0.005
"""Below this share of the frame an instance counts as not visible (0.5%: 1,536 px at 640 x 480)."""
SMALL_FRACTION = 0.02
DEFAULT_SUCCESS_DISTANCE_M = 1.0
OVERHANG_REPORT_M = 0.15
"""An instance whose footprint reaches more than this past its goal channel (three cells) is listed."""
LEAK_DEPTH_M = 0.3
LEAK_MIN_FRACTION = 0.001
"""An instance leaks in a frame when this share of the frame sees it through a wall."""
FOOTPRINT_MARGIN_M = 0.05
PIXEL_STRIDE = 4
MIN_TILT_RAD, MAX_TILT_RAD = -math.radians(60.0), math.radians(30.0)


@dataclass(frozen=True)
class AuditGrids:
    """What the audit needs of a loaded scene: where the agent stands, and what is open space."""

    frame: GridFrame
    stand: BoolGrid  # (H, W) cells the agent can stand on
    open_space: BoolGrid  # (H, W) free floor or an object's footprint: not a wall
    success_distance_m: float = DEFAULT_SUCCESS_DISTANCE_M
    goal_channel_distance_m: dict[str, npt.NDArray[np.float64]] | None = None
    """Per goal category, each cell's distance to the cells the task's success region grows from
    (Gibson's channel), if the task has them: one distance transform per category and scene."""


@dataclass
class InstanceVisibility:
    scene: str
    instance_id: int
    category: str
    x_m: float
    y_m: float
    stand_cells: int
    views: int
    best_fraction: float
    best_pose: tuple[float, float, float, float] | None  # x_m, y_m, yaw_rad, tilt_rad
    overhang_m: float | None = None
    """How far its rendered footprint reaches past its category's goal channel (None: no channel)."""

    @property
    def visible(self) -> bool:
        return self.best_fraction >= VISIBLE_FRACTION


@dataclass
class SceneAudit:
    scene: str
    instances: list[InstanceVisibility] = field(default_factory=list)
    frames: int = 0
    leak_frames: int = 0
    warnings: list[str] = field(default_factory=list)

    @property
    def never_visible(self) -> list[InstanceVisibility]:
        return [i for i in self.instances if i.stand_cells > 0 and i.views > 0 and not i.visible]

    @property
    def overhanging(self) -> list[InstanceVisibility]:
        return [i for i in self.instances if i.overhang_m is not None and i.overhang_m > OVERHANG_REPORT_M]

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["never_visible"] = [asdict(i) for i in self.never_visible]
        out["overhanging"] = [asdict(i) for i in self.overhanging]
        out["leak_fraction"] = self.leak_frames / self.frames if self.frames else 0.0
        return out


def footprint_cells(obj: SceneObject, frame: GridFrame, margin_m: float = 0.0) -> BoolGrid:
    """Cells whose centre lies within ``margin_m`` of the object's footprint box."""
    h, w = frame.shape
    rows, cols = np.mgrid[0:h, 0:w]
    xs = frame.x_min_m + (cols + 0.5) * frame.cell_size_m
    ys = frame.y_max_m - (rows + 0.5) * frame.cell_size_m
    points = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, obj.box.base_z_m)], axis=1)
    return obj.box.contains(points, margin_m).reshape(h, w)


def success_region(obj: SceneObject, frame: GridFrame, distance_m: float) -> BoolGrid:
    """Cells within ``distance_m`` of the object's footprint (the protocol's disk dilation)."""
    footprint = footprint_cells(obj, frame)
    if not footprint.any():  # thinner than a cell: its centre's cell
        row, col = frame.cell_of(*obj.box.center_xy)
        if frame.contains(row, col):
            footprint[row, col] = True
    return np.asarray(ndimage.distance_transform_edt(~footprint) * frame.cell_size_m <= distance_m)


def channel_distance_m(channel: BoolGrid, frame: GridFrame) -> npt.NDArray[np.float64]:
    """Each cell's distance to the nearest cell of ``channel``, in metres (inf: an empty channel)."""
    if not channel.any():
        return np.full(channel.shape, math.inf)
    return np.asarray(ndimage.distance_transform_edt(~channel)) * frame.cell_size_m


def overhang_m(obj: SceneObject, frame: GridFrame, distance_m: npt.NDArray[np.float64]) -> float:
    """The farthest cell of the object's footprint (cell centres inside its box) from its goal
    channel, given the channel's :func:`channel_distance_m` (0: the footprint lies on the channel)."""
    footprint = footprint_cells(obj, frame)
    if not footprint.any():
        return 0.0 if np.isfinite(distance_m).any() else math.inf
    return round(float(distance_m[footprint].max()), 3)


def grids_of(scene: Scene, nav: NavGrid) -> AuditGrids:
    """Stand cells (where the agent may be), open space (the grid's free floor or a footprint), the
    success distance of a scene (its task's, or 1 m) and its task's goal channels (Gibson's)."""
    open_space = nav.free.copy()
    for obj in scene.objects:
        open_space |= footprint_cells(obj, nav.frame, FOOTPRINT_MARGIN_M)
    success_m = scene.task.success_distance_m if scene.task is not None else DEFAULT_SUCCESS_DISTANCE_M
    channels = None
    task_grids = getattr(scene.task, "grids", None)
    if task_grids is not None and task_grids.frame == nav.frame:
        from services.sim.gibson.build import OBJNAV_NAMES  # only scenes of the Gibson protocol

        channels = {
            c: channel_distance_m(np.asarray(task_grids.objects[OBJNAV_NAMES.index(c)], bool), nav.frame)
            for c in GOAL_CATEGORIES
        }
    return AuditGrids(nav.frame, np.asarray(nav.navigable, bool), open_space, success_m, channels)


def spread_cells(cells: npt.NDArray[np.int64], first: int, count: int) -> list[int]:
    """Indices of ``count`` of the (N, 2) cells spread apart (farthest-point order from ``first``)."""
    chosen = [first]
    dist = np.hypot(*(cells - cells[first]).T)
    while len(chosen) < min(count, len(cells)):
        nxt = int(np.argmax(dist))
        if dist[nxt] == 0:
            break
        chosen.append(nxt)
        dist = np.minimum(dist, np.hypot(*(cells - cells[nxt]).T))
    return chosen


def view_poses(
    obj: SceneObject, grids: AuditGrids, sensor_height_m: float, count: int = VIEWS_PER_INSTANCE
) -> tuple[int, list[AgentState]]:
    """Stand cells of the instance's success region, and up to ``count`` poses spread over them,
    each looking at the instance's centre (tilt: the agent's nearest tilt step)."""
    region = success_region(obj, grids.frame, grids.success_distance_m) & grids.stand
    cells = np.argwhere(region)
    if len(cells) == 0 or count <= 0:
        return len(cells), []
    cx, cy = obj.box.center_xy
    xy = np.array([grids.frame.xy_of(r, c) for r, c in cells])
    first = int(np.argmin(np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)))
    poses = []
    step = math.radians(TILT_ANGLE_DEG)
    centre_z = obj.box.base_z_m + obj.box.size_m[2] / 2
    for k in spread_cells(cells, first, count):
        x, y = float(xy[k, 0]), float(xy[k, 1])
        elevation = math.atan2(centre_z - sensor_height_m, max(math.hypot(cx - x, cy - y), 1e-6))
        tilt = min(MAX_TILT_RAD, max(MIN_TILT_RAD, round(elevation / step) * step))
        poses.append(AgentState(x, y, math.atan2(cy - y, cx - x), tilt))
    return len(cells), poses


def pixel_points_xy(
    depth_m: npt.NDArray[np.float32], camera: Camera, state: AgentState
) -> npt.NDArray[np.float64]:
    """(H, W, 2) world (x, y) of every pixel's depth reading (planar depth, pinhole camera)."""
    h, w = depth_m.shape
    f = camera.focal_px * (w / camera.width_px)
    u = (np.arange(w) + 0.5 - w / 2) / f
    v = (np.arange(h) + 0.5 - h / 2) / f
    cyaw, syaw = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    ct, st = math.cos(state.tilt_rad), math.sin(state.tilt_rad)
    forward = np.array([cyaw * ct, syaw * ct])
    right = np.array([syaw, -cyaw])
    up = np.array([-cyaw * st, -syaw * st])
    d = depth_m.astype(np.float64)[..., None]
    offset = forward + right * u[None, :, None] - up * v[:, None, None]
    out: npt.NDArray[np.float64] = np.array([state.x_m, state.y_m]) + d * offset
    return out


def wall_depth_m(
    start_xy: tuple[float, float], ends_xy: npt.NDArray[np.float64], grids: AuditGrids
) -> npt.NDArray[np.float64]:
    """Per (N, 2) end point: metres of the straight ray from the start that cross cells that are
    not open space (walls), sampled every half cell."""
    frame = grids.frame
    step = frame.cell_size_m / 2
    length = np.hypot(ends_xy[:, 0] - start_xy[0], ends_xy[:, 1] - start_xy[1])
    samples = max(2, math.ceil(float(length.max(initial=0.0)) / step) + 1)
    t = np.linspace(0.0, 1.0, samples)[None, :]
    xs = start_xy[0] + t * (ends_xy[:, :1] - start_xy[0])
    ys = start_xy[1] + t * (ends_xy[:, 1:] - start_xy[1])
    rows = np.floor((frame.y_max_m - ys) / frame.cell_size_m).astype(np.int64)
    cols = np.floor((xs - frame.x_min_m) / frame.cell_size_m).astype(np.int64)
    inside = (rows >= 0) & (rows < frame.shape[0]) & (cols >= 0) & (cols < frame.shape[1])
    solid = np.ones(rows.shape, bool)
    solid[inside] = ~grids.open_space[rows[inside], cols[inside]]
    # the last samples lie on the object's own surface: only what lies before them counts
    solid[:, -2:] = False
    through: npt.NDArray[np.float64] = solid.sum(axis=1) * (length / (samples - 1))
    return through


def leaking_ids(
    obs: Observation, camera: Camera, state: AgentState, grids: AuditGrids, ids: Iterable[int]
) -> list[int]:
    """Instance ids seen, in this frame, through more than :data:`LEAK_DEPTH_M` of wall."""
    sem = obs.semantic[::PIXEL_STRIDE, ::PIXEL_STRIDE]
    depth = obs.depth_m[::PIXEL_STRIDE, ::PIXEL_STRIDE]
    points = pixel_points_xy(depth, camera, state)
    min_pixels = max(1, int(LEAK_MIN_FRACTION * sem.size))
    out = []
    for instance in ids:
        mask = (sem == instance) & (depth > 0)
        if int(mask.sum()) < min_pixels:
            continue
        through = wall_depth_m((state.x_m, state.y_m), points[mask], grids)
        if int((through > LEAK_DEPTH_M).sum()) >= min_pixels:
            out.append(instance)
    return out


def audit_scene(
    scene_id: str,
    objects: list[SceneObject],
    grids: AuditGrids,
    render: Callable[[AgentState], Observation],
    camera: Camera,
    views: int = VIEWS_PER_INSTANCE,
) -> SceneAudit:
    """Render every goal instance from its success region; count never-visible instances and leaks."""
    audit = SceneAudit(scene_id)
    object_ids = [o.instance_id for o in objects]
    for obj in objects:
        if obj.category not in GOAL_CATEGORIES:
            continue
        stand, poses = view_poses(obj, grids, camera.sensor_height_m, views)
        cx, cy = obj.box.center_xy
        result = InstanceVisibility(
            scene_id, obj.instance_id, obj.category, cx, cy, stand, len(poses), 0.0, None
        )
        if grids.goal_channel_distance_m is not None and obj.category in grids.goal_channel_distance_m:
            result.overhang_m = overhang_m(obj, grids.frame, grids.goal_channel_distance_m[obj.category])
        if stand == 0:
            audit.warnings.append(
                f"{scene_id}: {obj.category} #{obj.instance_id} at ({cx:.2f}, {cy:.2f}) has no cell the "
                f"agent can stand on within {grids.success_distance_m:g} m: it cannot be a goal"
            )
        for pose in poses:
            obs = render(pose)
            share = float((obs.semantic == obj.instance_id).mean())
            if share > result.best_fraction:
                result.best_fraction = share
                result.best_pose = (pose.x_m, pose.y_m, pose.yaw_rad, pose.tilt_rad)
            audit.frames += 1
            if leaking_ids(obs, camera, pose, grids, object_ids):
                audit.leak_frames += 1
        audit.instances.append(result)
    return audit
