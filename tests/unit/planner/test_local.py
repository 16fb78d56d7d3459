"""The in-process client: same methods and return types as the HTTP client, state in memory."""

from __future__ import annotations

import numpy as np
import pytest

from objnav.contracts.common import Action, Pose
from objnav.contracts.planner import Goal, GoalKind, PlannerError, PlanRequest, PlanResponse
from objnav.errors import ObjnavError
from objnav.geometry import MapGeometry
from objnav.layout_map import LayoutMap
from services.planner.local import LocalPlannerClient

GEO = MapGeometry(120, 0.05)
C = 60


def test_local_client_plans_keeps_stuck_state_and_draws() -> None:
    layout = LayoutMap.empty(GEO)
    layout.obstacle[C - 10, :] = layout.obstacle[C + 10, :] = True
    local = LocalPlannerClient(lambda episode: (layout, 7) if episode == "e" else None)
    body = PlanRequest(
        episode_id="e",
        pose=Pose(x_m=0.0, y_m=0.0, heading_rad=0.0),
        goal=Goal(kind=GoalKind.OBJECT, cells=[(C, C + 40)]),
    )
    first = local.plan(body)
    assert isinstance(first, PlanResponse) and first.action == Action.MOVE_FORWARD and first.map_version == 7
    second = local.plan(body.model_copy(update={"collided": True}))
    assert second.failed_moves == 1 and second.collision_cells_marked > 0
    assert local.debug_png("e").startswith(b"\x89PNG")
    local.reset("e")
    with pytest.raises(ObjnavError) as err:
        local.debug_png("e")
    assert err.value.code == PlannerError.PLAN_NOT_FOUND
    with pytest.raises(ObjnavError) as err:
        local.plan(body.model_copy(update={"episode_id": "other"}))
    assert err.value.code == PlannerError.MAP_NOT_FOUND
    assert np.array_equal(layout.collision, np.zeros_like(layout.collision)), "the map itself is not written"
