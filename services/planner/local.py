"""In-process planner client: the same methods and return types as :class:`PlannerClient`.

No HTTP and no Redis: stuck state lives in a dict, and the episode's map comes from a
``map_source`` (for example the in-process mapper). The orchestrator's fast path and
the benchmarks' baseline.
"""

from __future__ import annotations

from collections.abc import Callable

from objnav import keys
from objnav.contracts.planner import InlinePlanRequest, PlannerError, PlanRequest, PlanResponse
from objnav.errors import ObjnavError
from objnav.layout_map import LayoutMap
from services.planner.core.cache import FieldCache
from services.planner.core.planner import Planner
from services.planner.planning import debug_picture, plan_for_episode
from services.planner.state import MemoryStates

MapSource = Callable[[str], tuple[LayoutMap, int | None] | None]
"""episode id -> (its layout map, the map's version or None), or None if there is no map."""


class LocalPlannerClient:
    service = "planner"

    def __init__(self, map_source: MapSource | None = None, cache_entries: int = 32) -> None:
        self.map_source = map_source
        self.planner = Planner(FieldCache(cache_entries) if cache_entries else None)
        self.states = MemoryStates()

    def _map(self, episode_id: str) -> tuple[LayoutMap, int | None]:
        found = self.map_source(episode_id) if self.map_source else None
        if found is None:
            raise ObjnavError(PlannerError.MAP_NOT_FOUND, f"no map for episode {episode_id!r}")
        return found

    def plan(self, request: PlanRequest) -> PlanResponse:
        keys.check_id(request.episode_id, "episode id")
        layout, version = self._map(request.episode_id)
        return plan_for_episode(self.planner, layout, version, request, self.states)

    def plan_inline(self, request: InlinePlanRequest, layout: LayoutMap) -> PlanResponse:
        if request.episode_id is not None:
            keys.check_id(request.episode_id, "episode id")
        return plan_for_episode(self.planner, layout, None, request, self.states)

    def debug_png(self, episode_id: str) -> bytes:
        keys.check_id(episode_id, "episode id")
        state = self.states.load(episode_id)
        if not state.last_request:
            raise ObjnavError(PlannerError.PLAN_NOT_FOUND, f"no plan was made for episode {episode_id!r} yet")
        layout, version = self._map(episode_id)
        return debug_picture(self.planner, layout, version, state)

    def reset(self, episode_id: str) -> None:
        self.states.states.pop(episode_id, None)
        if self.planner.cache is not None:
            self.planner.cache.drop(episode_id)
