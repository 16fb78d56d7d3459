"""Per-episode stuck state: failed forward moves become collision cells and are not tried again
from the same pose; the path the agent walked stays traversable; bounded replans per goal.

Kept small and JSON-serialisable, because the service stores it in Redis after every
plan (any replica can serve the next step of any episode).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from objnav.contracts.common import Action, Pose
from objnav.geometry import MapGeometry, wrap_angle_rad

MAX_COLLISION_CELLS = 5000
"""Collision cells kept per episode (oldest dropped first): bounds the state's size."""
REPEAT_POSITION_M = 0.05
"""A blocked move that left the agent within this of its last position widens the marked band."""
# L3MVN's collision band: `length` cells deep, `width` cells wide, starting `buf` cells ahead
# (20 cm: just beyond the 18 cm body), widened to 3 and 5 cells on repeated failures.
BAND_BUF_CELLS = 4
BAND_LENGTH_CELLS = 2
BAND_MAX_WIDTH_CELLS = 5
MAX_BLOCKED_MOVES = 64
"""Failed forward moves remembered per episode (oldest dropped first)."""
MAX_VISITED_CELLS = 3000
"""Cells of the walked path kept per episode (oldest dropped first; 500 steps of 0.25 m are 2,500)."""
MAX_WALKED_SEGMENT_M = 1.0
"""A pose further than this from the last one jumped (a new start, a relocalised robot): no path
is drawn between them."""
SAME_HEADING_RAD = 1e-3
"""Headings this close are one (turns are whole multiples of the turn angle)."""


@dataclass
class EpisodeState:
    """What the planner remembers of one episode between steps."""

    goal_key: str = ""
    last_pose: tuple[float, float, float] | None = None
    last_action: str | None = None
    band_width_cells: int = 1
    collision_cells: list[tuple[int, int]] = field(default_factory=list)
    collisions_marked: int = 0
    """Cells ever marked (the list drops the oldest): tells cached fields the cells changed."""
    failed_moves: int = 0
    blocked_moves: list[tuple[float, float, float]] = field(default_factory=list)
    """(x_m, y_m, heading_rad) of forward moves that failed: the same move from the same pose fails
    again, so it is not planned again (:func:`free_heading`)."""
    visited_cells: list[tuple[int, int]] = field(default_factory=list)
    """Cells the agent's centre passed through (the segments between its planned poses): it fitted
    there, so they stay traversable where the obstacle dilation closes a gap the map draws too
    narrow (SemExp's and L3MVN's visited map), unless a failed move marked them."""
    best_remaining_m: float | None = None
    plans_without_progress: int = 0
    steps: int = 0
    last_step: int | None = None
    last_request: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, value: dict[str, Any]) -> EpisodeState:
        state = cls(**{k: v for k, v in value.items() if k in cls.__dataclass_fields__})
        state.last_pose = tuple(state.last_pose) if state.last_pose else None  # type: ignore[assignment]
        state.collision_cells = [(int(r), int(c)) for r, c in state.collision_cells]
        state.blocked_moves = [(float(x), float(y), float(h)) for x, y, h in state.blocked_moves]
        state.visited_cells = [(int(r), int(c)) for r, c in state.visited_cells]
        return state

    def copy(self) -> EpisodeState:
        """A working copy: changing it (its cell and move lists included) leaves this one as it is."""
        return replace(
            self,
            collision_cells=list(self.collision_cells),
            blocked_moves=list(self.blocked_moves),
            visited_cells=list(self.visited_cells),
        )

    def update_from(self, other: EpisodeState) -> None:
        """Take every field of ``other`` (a working copy that succeeded), in place."""
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(other, name))

    def start_goal(self, goal_key: str) -> bool:
        """Reset the per-goal counters when the goal changed; True if it did."""
        if goal_key == self.goal_key:
            return False
        self.goal_key = goal_key
        self.failed_moves = 0
        self.best_remaining_m = None
        self.plans_without_progress = 0
        return True

    def record_progress(self, remaining_m: float, min_gain_m: float, rebase_m: float) -> None:
        """Count plans that bring the agent no closer than its best so far.

        A jump of more than ``rebase_m`` above the best means the map changed (a wall
        found on the way): the count starts again from the new, longer distance.
        """
        best = self.best_remaining_m
        if best is None or remaining_m < best - min_gain_m or remaining_m > best + rebase_m:
            self.best_remaining_m = remaining_m
            self.plans_without_progress = 0
        else:
            self.plans_without_progress += 1


def forward_failed(state: EpisodeState, pose: Pose, collided: bool, collision_threshold_m: float) -> bool:
    """Whether the previous action was a forward move that did not move the agent."""
    if state.last_action != Action.MOVE_FORWARD or state.last_pose is None:
        return False
    x0, y0, _ = state.last_pose
    return collided or math.hypot(pose.x_m - x0, pose.y_m - y0) < collision_threshold_m


def mark_collision(state: EpisodeState, pose: Pose, geometry: MapGeometry) -> list[tuple[int, int]]:
    """Mark the band of cells in front of the last pose as collisions; return the new cells."""
    assert state.last_pose is not None
    x0, y0, heading0 = state.last_pose
    buf, length = BAND_BUF_CELLS, BAND_LENGTH_CELLS
    if _same_position(pose, x0, y0):
        state.band_width_cells += 2
        if state.band_width_cells > BAND_MAX_WIDTH_CELLS:
            # Still stuck with the widest band: mark deeper, starting closer.
            buf, length = BAND_BUF_CELLS - 1, 2 * BAND_LENGTH_CELLS
        state.band_width_cells = min(state.band_width_cells, BAND_MAX_WIDTH_CELLS)
    else:
        state.band_width_cells = 1
    width = state.band_width_cells
    cos_h, sin_h = math.cos(heading0), math.sin(heading0)
    cs = geometry.cell_size_m
    band: list[tuple[int, int]] = []
    for i in range(length):
        for j in range(width):
            ahead, side = (i + buf) * cs, (j - width // 2) * cs
            band.append(
                geometry.cell_of(x0 + ahead * cos_h + side * sin_h, y0 + ahead * sin_h - side * cos_h)
            )
    new = _add_cells(state.collision_cells, band, geometry, MAX_COLLISION_CELLS)
    state.collisions_marked += len(new)
    return new


def _add_cells(
    kept: list[tuple[int, int]], cells: list[tuple[int, int]], geometry: MapGeometry, max_cells: int
) -> list[tuple[int, int]]:
    """Append to ``kept`` the ``cells`` on the grid it does not hold yet (in order, once each), drop
    its oldest beyond ``max_cells``; return the cells added."""
    known = set(kept)
    new: list[tuple[int, int]] = []
    for cell in cells:
        if geometry.contains(*cell) and cell not in known:
            known.add(cell)
            new.append(cell)
    kept.extend(new)
    del kept[:-max_cells]
    return new


def record_walk(state: EpisodeState, pose: Pose, geometry: MapGeometry) -> None:
    """Add the cells of the straight walk from the last planned pose to ``pose`` to the visited
    path (nothing for a turn, the first plan, or a jump)."""
    if state.last_pose is None:
        return
    x0, y0, _ = state.last_pose
    length_m = math.hypot(pose.x_m - x0, pose.y_m - y0)
    if length_m < REPEAT_POSITION_M or length_m > MAX_WALKED_SEGMENT_M:
        return
    n = math.ceil(length_m / (geometry.cell_size_m / 2))
    walk = [
        geometry.cell_of(x0 + (pose.x_m - x0) * i / n, y0 + (pose.y_m - y0) * i / n) for i in range(n + 1)
    ]
    _add_cells(state.visited_cells, walk, geometry, MAX_VISITED_CELLS)


def remember_blocked_move(state: EpisodeState) -> None:
    """Note that the forward move from ``state.last_pose`` failed."""
    assert state.last_pose is not None
    if state.last_pose not in state.blocked_moves:
        state.blocked_moves.append(state.last_pose)
    del state.blocked_moves[:-MAX_BLOCKED_MOVES]


def blocked_headings(state: EpisodeState, pose: Pose) -> list[float]:
    """Headings in which a forward move already failed from where ``pose`` stands."""
    return [h for x, y, h in state.blocked_moves if _same_position(pose, x, y)]


def _same_position(pose: Pose, x_m: float, y_m: float) -> bool:
    return abs(pose.x_m - x_m) < REPEAT_POSITION_M and abs(pose.y_m - y_m) < REPEAT_POSITION_M


def heading_blocked(heading_rad: float, blocked_rad: list[float]) -> bool:
    """Whether ``heading_rad`` is one of ``blocked_rad``."""
    return any(abs(wrap_angle_rad(heading_rad - b)) < SAME_HEADING_RAD for b in blocked_rad)


def free_heading(
    heading_rad: float, desired_rad: float, blocked_rad: list[float], turn_angle_rad: float
) -> float | None:
    """Of the headings the agent can turn to (its own plus whole turns), the one nearest
    ``desired_rad`` in which no forward move failed; ties go to the smaller turn, then left.
    None when every heading is blocked."""
    turns = max(round(2.0 * math.pi / turn_angle_rad), 1)
    best: tuple[float, float, float] | None = None
    chosen = None
    for k in range(turns):
        candidate = wrap_angle_rad(heading_rad + k * turn_angle_rad)
        if heading_blocked(candidate, blocked_rad):
            continue
        turn = wrap_angle_rad(candidate - heading_rad)
        key = (round(abs(wrap_angle_rad(candidate - desired_rad)), 6), round(abs(turn), 6), -turn)
        if best is None or key < best:
            best, chosen = key, candidate
    return chosen
