"""Literal mapper and planner answers the orchestrator's unit tests hand to the episode loop."""

from __future__ import annotations

from collections.abc import Sequence

from objnav.contracts.common import Action
from objnav.contracts.mapper import Frontier, FrontiersResponse
from objnav.contracts.planner import PlanResponse, PlanStatus


def frontier(row: int, col: int, *, size_cells: int = 10, distance_m: float = 1.0) -> Frontier:
    """A one-cell frontier at (row, col), utility = its size, no observation attached."""
    return Frontier(
        id=f"r{row}c{col}",
        rank=0,
        cell=(row, col),
        x_m=0.0,
        y_m=0.0,
        centroid_cell=(row, col),
        centroid_xy_m=(0.0, 0.0),
        size_cells=size_cells,
        distance_m=distance_m,
        utility=float(size_cells),
        cells=[(row, col)],
        observation_keys=[],
        observation_indices=[],
    )


def frontiers_response(
    episode_id: str, frontiers: Sequence[Frontier], observations: int = 0
) -> FrontiersResponse:
    """The mapper's answer with ``frontiers``, the agent at the map's centre."""
    return FrontiersResponse(
        episode_id=episode_id,
        map_version=0,
        agent_cell=(480, 480),
        window_origin_cell=(240, 240),
        window_size_cells=480,
        observations=observations,
        frontiers=list(frontiers),
    )


def plan_response(action: Action | None, status: PlanStatus) -> PlanResponse:
    """The planner's answer, the agent at the map's centre, planned on the whole map."""
    return PlanResponse(
        action=action,
        status=status,
        agent_cell=(480, 480),
        start_cell=(480, 480),
        goal_cells_used=1,
        recomputed=True,
        window=(0, 0, 960, 960),
    )
