"""HTTP client of the planner service; methods mirror ``services.planner.local.LocalPlannerClient``."""

from __future__ import annotations

import numpy as np

from objnav.clients.base import ServiceClient
from objnav.contracts.planner import INLINE_MAP_CHANNELS, InlinePlanRequest, PlanRequest, PlanResponse
from objnav.encoding import ARRAY_MEDIA_TYPE, encode_array
from objnav.layout_map import LayoutMap


class PlannerClient(ServiceClient):
    service = "planner"

    def plan(self, request: PlanRequest) -> PlanResponse:
        """Next action on the episode's map in Redis (``POST /v1/plan``)."""
        return self.post_model("/v1/plan", request, PlanResponse)

    def plan_inline(self, request: InlinePlanRequest, layout: LayoutMap) -> PlanResponse:
        """Next action on a map sent with the request (``POST /v1/plan/inline``, multipart)."""
        # The map's own cell size wins over the request's default.
        request = request.model_copy(update={"cell_size_m": layout.geometry.cell_size_m})
        array = np.stack([getattr(layout, name) for name in INLINE_MAP_CHANNELS]).astype(bool)
        response = self.request(
            "POST",
            "/v1/plan/inline",
            data={"request": request.model_dump_json()},
            files={"map": ("map.onar", encode_array(array), ARRAY_MEDIA_TYPE)},
        )
        return PlanResponse.model_validate_json(response.content)

    def debug_png(self, episode_id: str) -> bytes:
        """PNG of the episode's last plan (``GET /v1/plan/{episode_id}/debug.png``)."""
        return self.request("GET", f"/v1/plan/{episode_id}/debug.png").content

    def reset(self, episode_id: str) -> None:
        """Forget the episode's stuck state (``DELETE /v1/plan/{episode_id}``)."""
        self.request("DELETE", f"/v1/plan/{episode_id}")
