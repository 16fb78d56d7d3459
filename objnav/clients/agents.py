"""HTTP client of the robot step API (``/v1/agents`` on the orchestrator)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from objnav.clients.base import ServiceClient
from objnav.contracts.agents import AgentInfo, AgentRequest, AgentStepMeta, AgentStepResponse
from objnav.contracts.common import Pose
from objnav.encoding import ARRAY_MEDIA_TYPE, encode_array

Part = tuple[str, bytes, str]
"""(file name, content, media type) of one multipart part."""


def array_part(name: str, array: npt.NDArray[np.generic]) -> Part:
    return (name, encode_array(array), ARRAY_MEDIA_TYPE)


def png_part(name: str, png: bytes) -> Part:
    """An 8-bit RGB PNG (``rgb``) or a 16-bit grayscale PNG in millimetres (``depth``)."""
    return (f"{name}.png", png, "image/png")


class AgentClient(ServiceClient):
    service = "orchestrator"

    def open(self, request: AgentRequest) -> AgentInfo:
        return self.post_model("/v1/agents", request, AgentInfo)

    def info(self, agent_id: str) -> AgentInfo:
        return self.get_model(f"/v1/agents/{agent_id}", AgentInfo)

    def close(self, agent_id: str) -> None:
        self.request("DELETE", f"/v1/agents/{agent_id}")

    def step(
        self,
        agent_id: str,
        step: int,
        pose: Pose,
        rgb: npt.NDArray[np.uint8] | Part,
        depth_m: npt.NDArray[np.float32] | Part,
        *,
        collided: bool = False,
        semantic: npt.NDArray[np.int32] | None = None,
        instance_categories: Mapping[str, str] | None = None,
    ) -> AgentStepResponse:
        """One step: ``rgb`` (H, W, 3) uint8 and ``depth_m`` (H, W) float32 metres, as arrays (sent
        exactly) or as ready parts (:func:`png_part`); ``semantic`` for the ground-truth detector."""
        meta = AgentStepMeta(
            step=step,
            pose=pose,
            collided=collided,
            instance_categories=dict(instance_categories) if instance_categories is not None else None,
        )
        files: dict[str, Part] = {
            "meta": ("meta.json", meta.model_dump_json().encode(), "application/json"),
            "rgb": rgb if isinstance(rgb, tuple) else array_part("rgb", rgb),
            "depth": depth_m if isinstance(depth_m, tuple) else array_part("depth", depth_m),
        }
        if semantic is not None:
            files["semantic"] = array_part("semantic", semantic)
        response = self.request("POST", f"/v1/agents/{agent_id}/steps", files=files)
        return AgentStepResponse.model_validate_json(response.content)
