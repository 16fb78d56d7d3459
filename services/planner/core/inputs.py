"""What one plan reads and what it returns: the map channels, the checked request, the window
it is planned in, and the plan."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import GoalKind, PlannerError, PlanOptions, PlanStatus
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.grids import BoolGrid, Float32Grid
from services.planner.core.grid import Cell
from services.planner.core.stuck import EpisodeState
from services.planner.core.window import Window


@dataclass
class MapGrids:
    """The map channels the planner reads, shape (N, N) bool, and the stored map's version."""

    obstacle: BoolGrid
    collision: BoolGrid
    geometry: MapGeometry
    version: int | None = None


@dataclass
class Plan:
    action: Action | None
    status: PlanStatus
    short_term_goal: Cell | None
    path: list[Cell]
    remaining_m: float | None
    agent_cell: Cell
    start_cell: Cell
    goal_cells_used: int
    failed_moves: int
    collision_cells_marked: int
    recomputed: bool
    window: Window
    notes: list[str] = field(default_factory=list)
    field: Float32Grid | None = None
    """Distance field over ``window`` (cells); for pictures, not for the wire."""
    traversable: BoolGrid | None = None


def goal_key_of(kind: GoalKind, cells: npt.NDArray[np.int64]) -> str:
    digest = hashlib.blake2b(kind.value.encode(), digest_size=12)
    digest.update(np.ascontiguousarray(np.unique(cells, axis=0), np.int64).tobytes())
    return digest.hexdigest()


def check_inputs(grids: MapGrids, pose: Pose, goal_cells: npt.NDArray[np.int64]) -> Cell:
    """Typed errors for a pose or goal outside the map; returns the agent's cell."""
    geo = grids.geometry
    agent = geo.cell_of(pose.x_m, pose.y_m)
    if not geo.contains(*agent):
        raise ObjnavError(
            PlannerError.POSE_OUTSIDE_MAP,
            f"pose ({pose.x_m:.2f}, {pose.y_m:.2f}) m is cell {agent}, outside the "
            f"{geo.size_cells}x{geo.size_cells} map",
            cell=list(agent),
        )
    if goal_cells.ndim != 2 or goal_cells.shape[1] != 2 or len(goal_cells) == 0:
        raise ObjnavError(PlannerError.GOAL_OUTSIDE_MAP, "the goal has no cells")
    outside = (goal_cells < 0).any(axis=1) | (goal_cells >= geo.size_cells).any(axis=1)
    if outside.any():
        first = goal_cells[int(np.argmax(outside))]
        raise ObjnavError(
            PlannerError.GOAL_OUTSIDE_MAP,
            f"{int(outside.sum())} goal cell(s) outside the {geo.size_cells}x{geo.size_cells} map, "
            f"e.g. {first.tolist()}",
            cells_outside=int(outside.sum()),
        )
    return agent


@dataclass(frozen=True)
class PlanInputs:
    """One checked plan request: what every step of :meth:`Planner.plan` reads. ``state`` is
    the working copy of the episode's stuck state (committed only when the plan succeeds)."""

    grids: MapGrids
    pose: Pose
    agent: Cell
    kind: GoalKind
    goal_cells: npt.NDArray[np.int64]
    field_key: str
    options: PlanOptions
    state: EpisodeState


@dataclass(frozen=True)
class WindowView:
    """The window a plan is made in: its box in map cells and its traversable cells."""

    window: Window
    whole: bool
    traversable: BoolGrid
    agent: Cell
    """The agent's cell in window coordinates."""
    walked_only: BoolGrid
    """Traversable cells only the agent's walked path opens (the dilated obstacles cover them)."""

    def to_map(self, cell: Cell) -> Cell:
        return cell[0] + self.window[0], cell[1] + self.window[1]


def fractional_cell(geometry: MapGeometry, pose: Pose) -> tuple[float, float]:
    """The pose's (row, col) in map cells, not rounded."""
    row0, col0 = geometry.origin_cell
    return row0 - pose.y_m / geometry.cell_size_m, col0 + pose.x_m / geometry.cell_size_m
