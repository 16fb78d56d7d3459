"""The Gibson ObjectNav protocol of SemExp / L3MVN / the thesis, as a scene's task.

- geodesic grid: the navigable channel dilated by a disk of 2 cells (the agent moves on it,
  less object footprints, the cells next to them and cells nearer a wall than the camera's
  near plane);
- goal region: the goal category's channel dilated by a disk of 1.0 m (20 cells);
- distance to goal: geodesic distance to that region (FMM on grid | region, as SemExp's
  ``FMMPlanner.set_multi_goal`` unmasks the goal cells);
- success: ``stop`` called with the agent's cell inside the region (distance 0);
- SPL: Habitat's S * l / max(p, l), l the geodesic distance from the start to the region
  (SemExp's code adds the 1.0 m success distance to l; we keep Habitat's definition);
- starts: on the navigable channel itself, 1.5 m to 100 m from the region.

A :class:`~services.sim.core.scene.Scene` carrying a ``task`` is run by
:class:`~services.sim.world.World` with the task's grid, goal fields, starts and metrics.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from objnav.contracts.common import AGENT_RADIUS_M
from objnav.contracts.gibson import GIBSON_PROTOCOL
from objnav.grids import BoolGrid, Float64Grid
from services.sim.core import episode as ep
from services.sim.core.agent import AgentState
from services.sim.core.geodesic import distance_at, geodesic_field
from services.sim.core.navgrid import NavGrid
from services.sim.core.render import NEAR_CLIP_M
from services.sim.core.scene import SceneObject
from services.sim.gibson.build import OBJNAV_NAMES, GibsonGrids

GEODESIC_DILATION_CELLS = 2
SUCCESS_DISTANCE_M = 1.0
MIN_START_DISTANCE_M = 1.5
MAX_START_DISTANCE_M = 100.0


def dilate_disk(mask: BoolGrid, radius_cells: float) -> BoolGrid:
    """``mask`` dilated by a disk (cells whose centre lies within ``radius_cells`` of a mask cell),
    as ``skimage.morphology.binary_dilation(mask, disk(r))``."""
    if not mask.any():
        return np.zeros_like(mask)
    return np.asarray(ndimage.distance_transform_edt(~mask) <= radius_cells)


@dataclass
class GibsonTask:
    grids: GibsonGrids
    protocol: str = GIBSON_PROTOCOL
    start_range_m: tuple[float, float] = (MIN_START_DISTANCE_M, MAX_START_DISTANCE_M)
    success_distance_m: float = SUCCESS_DISTANCE_M

    def __post_init__(self) -> None:
        frame = self.grids.frame
        self.geodesic_grid = dilate_disk(self.grids.navigable, GEODESIC_DILATION_CELLS)
        # the agent moves on the geodesic grid but not onto object footprints or the cells
        # beside them (SemExp's grid may reach into a footprint; Habitat's mesh stops the agent)
        # and keeps the camera beyond its near plane from every wall surface
        cs = frame.cell_size_m
        to_wall_m = ndimage.distance_transform_edt(~self.grids.walls) * cs - cs / 2
        self.motion_grid = (
            self.geodesic_grid
            & ~dilate_disk(np.asarray(self.grids.objects.any(axis=0), bool), 1)
            & (to_wall_m > NEAR_CLIP_M)
            & ~self.grids.partitions
        )
        self.start_cells = self.grids.navigable & self.motion_grid
        self.navgrid = NavGrid(frame, self.grids.floor, self.geodesic_grid, self.motion_grid, AGENT_RADIUS_M)

    def goal_region(self, category: str) -> BoolGrid:
        if category not in OBJNAV_NAMES:
            return np.zeros(self.grids.frame.shape, bool)
        channel = self.grids.objects[OBJNAV_NAMES.index(category)]
        return dilate_disk(channel, self.success_distance_m / self.grids.frame.cell_size_m)

    def goal_field(
        self, category: str, instances: list[SceneObject] | None = None
    ) -> tuple[BoolGrid, Float64Grid]:
        """The goal region and the geodesic distance (m) to it on the grid."""
        region = self.goal_region(category)
        field = geodesic_field(self.geodesic_grid | region, region, self.grids.frame.cell_size_m)
        return region, field

    def sample_start(
        self, nav: NavGrid, field_m: Float64Grid, scene_id: str, goal: str, index: int
    ) -> AgentState:
        """A start on the navigable channel within the start range (deterministic per index)."""
        lo, hi = self.start_range_m
        return ep.sample_start(
            replace(nav, navigable=self.start_cells), field_m, scene_id, goal, index, lo, hi
        )

    def metrics(self, state: ep.EpisodeState, field_m: Float64Grid, nav: NavGrid) -> ep.Metrics:
        dtg = distance_at(field_m, nav.frame, state.agent.x_m, state.agent.y_m)
        success = state.stopped and dtg == 0.0
        return ep.Metrics(dtg, success, ep.spl(success, state.geodesic_start_m, state.path_length_m))
