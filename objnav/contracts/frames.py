"""Frames: one observation's channels, stored in Redis under one key.

Any frame source writes them: the simulator, a real robot's bridge, or a user
uploading recorded data through ``PUT /v1/frames/{frame_id}/{channel}``.
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, Field

from objnav.encoding import ArraySpec

MAX_FRAME_SIDE_PX = 4096


class Channel(StrEnum):
    RGB = "rgb"
    DEPTH = "depth"
    SEMANTIC = "semantic"


CHANNEL_SPECS: dict[Channel, ArraySpec] = {
    Channel.RGB: ArraySpec("uint8", (None, None, 3), max_side=MAX_FRAME_SIDE_PX),
    Channel.DEPTH: ArraySpec("float32", (None, None), max_side=MAX_FRAME_SIDE_PX),
    Channel.SEMANTIC: ArraySpec("int32", (None, None), max_side=MAX_FRAME_SIDE_PX),
}
"""rgb: (H, W, 3) uint8; depth: (H, W) float32 metres (planar, 0 = no reading);
semantic: (H, W) int32 instance ids (0 = none)."""


class FrameInfo(BaseModel):
    frame_key: str = Field(description="Redis key of the frame (pass it to mapper, detector, scorer).")
    channels: dict[str, list[int]] = Field(description="Stored channels and their shapes.")
