"""Client of ``/v1/frames`` (served by the orchestrator): how a robot uploads observations."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from objnav.clients.base import ServiceClient
from objnav.contracts.frames import Channel, FrameInfo


class FramesClient(ServiceClient):
    service = "frames"

    def put_channel(self, frame_id: str, channel: Channel, array: npt.NDArray[np.generic]) -> FrameInfo:
        return self.put_array(f"/v1/frames/{frame_id}/{channel.value}", array, FrameInfo)

    def get_channel(self, frame_id: str, channel: Channel) -> npt.NDArray[np.generic]:
        return self.get_array(f"/v1/frames/{frame_id}/{channel.value}")

    def info(self, frame_id: str) -> FrameInfo:
        return self.get_model(f"/v1/frames/{frame_id}", FrameInfo)
