"""Reading an observation's inputs from a frame store (Redis ``Store`` or ``MemoryStore``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from pydantic import ValidationError

from objnav.contracts.common import Camera, Pose
from objnav.contracts.frames import CHANNEL_SPECS, Channel
from objnav.contracts.mapper import MapperError
from objnav.encoding import ArraySpec
from objnav.errors import ObjnavError


class FrameStore(Protocol):
    """What the mapper needs of a store: :class:`objnav.store.Store` and ``MemoryStore`` fit."""

    def get_frame(
        self, frame_key: str, channels: Sequence[str], specs: Mapping[str, ArraySpec] | None = None
    ) -> dict[str, npt.NDArray[np.generic]]: ...

    def get_frame_meta(self, frame_key: str) -> dict[str, Any]: ...


def frame_camera(meta: Mapping[str, Any], fallback: Camera | None, frame_key: str) -> Camera:
    """The camera from the frame's meta, else the request's; a typed error if neither."""
    raw = meta.get("camera")
    if raw:
        try:
            return Camera.model_validate(raw)
        except ValidationError as exc:
            raise ObjnavError(
                MapperError.NO_CAMERA, f"frame {frame_key!r} has an unreadable camera in its meta: {exc}"
            ) from None
    if fallback is not None:
        return fallback
    raise ObjnavError(
        MapperError.NO_CAMERA,
        f"frame {frame_key!r} names no camera in its meta; send `camera` with the request",
        frame_key=frame_key,
    )


def frame_pose(meta: Mapping[str, Any]) -> Pose | None:
    raw = meta.get("pose")
    try:
        return Pose.model_validate(raw) if raw else None
    except ValidationError:
        return None


def read_depth(frames: FrameStore, frame_key: str) -> npt.NDArray[np.float32]:
    """The frame's depth channel: (H, W) float32 (a typed 4xx otherwise, 404 if absent)."""
    depth = frames.get_frame(
        frame_key, [Channel.DEPTH.value], {Channel.DEPTH.value: CHANNEL_SPECS[Channel.DEPTH]}
    )
    return np.asarray(depth[Channel.DEPTH.value], np.float32)
