"""The mapper's numbers (thesis / L3MVN hyperparameters, see shared PROTOCOL.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from objnav.contracts.common import AGENT_RADIUS_M, FORWARD_STEP_M, GROUND_TRUTH_SOURCE
from objnav.geometry import MapGeometry


@dataclass(frozen=True)
class MapperConfig:
    """Everything the mapping, frontier and context cores need to know.

    Defaults are the thesis's values; the service builds one from its settings.
    """

    geometry: MapGeometry = field(default_factory=MapGeometry)
    # -- layout map -----------------------------------------------------------
    mapping_width_px: int = 160
    """Depth is subsampled to this width before projection (160 x 120 for 640 x 480)."""
    obstacle_min_height_m: float = 0.25
    obstacle_above_camera_m: float = 0.5
    """Obstacle band: from 0.25 m above the floor to camera height + 0.5 m."""
    vision_range_m: float = 5.0
    """Points farther than this (horizontally) from the agent are not mapped (100 cells)."""
    agent_radius_m: float = AGENT_RADIUS_M
    forward_step_m: float = FORWARD_STEP_M
    collision_length_m: float = 0.10
    """Depth of the strip marked in front of the agent's body when a forward move fails."""
    collision_width_m: float = 0.15
    """Width of that strip (3 cells, the widest SemExp/L3MVN's collision map grows to)."""
    max_step_m: float = 1.0
    """A pose that moves farther than this from the previous one is rejected (unless teleport)."""
    # -- frontiers -------------------------------------------------------------
    local_size_cells: int = 480
    frontier_close_kernel_cells: int = 5
    frontier_border_cells: int = 2
    frontier_obstacle_kernel_cells: int = 3
    frontier_max_dropped_area_cells: int = 4
    """Chains of this many cells or fewer are dropped."""
    frontier_min_distance_m: float = 0.5
    frontier_max_distance_m: float = 5.0
    frontier_near_m: float = 3.0
    frontier_near_bonus: float = 8.0
    frontier_count: int = 4
    frontier_path_obstacle_radius_cells: int = 3
    """A frontier's path distance is measured around obstacles grown by this disk: the planner's
    agent radius (``PlanOptions.obstacle_dilation_cells``), so the distance offered is the path the
    planner walks. Before, obstacles grew by one cell only: a frontier behind a gap the planner cannot
    pass was offered at 4.8 m while the planner's way to it was 17.7 m (Gibson's Woodbine), and the
    agent turned back every 10 steps for 100 steps."""
    frontier_narrow_radius_cells: int = 1
    """When no frontier at all (in range or beyond) can be reached around obstacles grown by
    ``frontier_path_obstacle_radius_cells``, the beyond-range query measures paths around obstacles
    grown by this disk instead: a doorway that the map draws a few cells too narrow (depth noise on
    its jambs) no longer shuts the agent in its first room for the rest of the episode (Gibson's
    Newfields: a 0.4-0.5 m door, 476 steps of random points). The planner squeezes through the same
    way (``PlanOptions.narrow_dilation_cells``); failed moves close a gap that is not passable."""
    frontier_path_goal_radius_cells: int = 10
    """The last stretch to the candidate cell may cross grown obstacles up to this far (the planner's
    goal region, ``PlanOptions.goal_dilation_cells``): a candidate next to a wall stays reachable."""
    # -- contextual representation --------------------------------------------
    fov_range_factor: float = 1.2
    """Triangle range = this x the farthest frontier cell (from the observation's position)."""
    fov_rays: int = 160
    """Visibility rays stored per observation across the HFOV (0.5 degree apart at 79 degrees)."""
    fov_max_range_m: float = 12.0
    """Rays are cast this far (half the local window); farther is never asked for in practice."""
    context_coverage: float = 0.5
    context_window_divisor: int = 6
    """Association window = local_size_cells / 6 around the frontier centroid (80 cells)."""
    context_max_frames: int = 8
    # -- goal localisation -------------------------------------------------------
    object_depth_band_m: float = 1.0
    """Box pixels farther than this behind the box's median depth are background, not the object."""
    object_depth_near_m: float = 0.35
    """Box pixels nearer than this in front of the box's median depth occlude the object: a coffee
    table in front of a couch, a table's edge in front of a chair. Kept, they put the object's cells
    on the occluder and the agent stops there, more than a metre from the object."""
    object_min_height_m: float = 0.1
    """Box pixels lower than this are the floor seen inside the box, around the object's outline.

    Without this cut a bed seen from the doorway puts object cells on the floor in front of it,
    and the agent stops short of it."""
    object_box_core: float = 0.5
    """Only the central part of a box (this fraction of its width and height) is projected: a box's
    margins hold what stands around or in front of the object (door jambs, other furniture)."""
    object_max_pixels: int = 4096
    """Box pixels are subsampled to at most about this many before projection."""
    exact_mask_sources: tuple[str, ...] = (GROUND_TRUTH_SOURCE,)
    """Detection sources whose masks are exact (the simulator's instance pixels): projected whole.
    Other masks are a model's predictions, which spill onto the floor, the wall behind and what
    stands in front; their pixels pass the box rule's depth tests (floor, background, occluder)."""

    @property
    def cell_size_m(self) -> float:
        return self.geometry.cell_size_m

    @property
    def vision_range_cells(self) -> int:
        return math.ceil(self.vision_range_m / self.cell_size_m)

    @property
    def context_half_window_cells(self) -> int:
        return self.local_size_cells // self.context_window_divisor // 2
