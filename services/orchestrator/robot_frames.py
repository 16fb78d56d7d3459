"""A robot's step body: its multipart parts decoded into checked arrays (no HTTP types here).

Images come as encoded arrays (``application/x-objnav-array``, exact) or PNG files (8-bit RGB;
16-bit grayscale depth in millimetres). Every array is checked against the session's camera
before anything is stored or mapped, so a refused frame changes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np
import numpy.typing as npt

from objnav.contracts.agents import DEPTH_PNG_M_PER_UNIT, AgentError
from objnav.contracts.common import Camera
from objnav.contracts.frames import CHANNEL_SPECS, Channel
from objnav.encoding import ARRAY_MEDIA_TYPE, decode_array
from objnav.errors import ArraySpecMismatchError, MalformedArrayError, ObjnavError

PNG_MEDIA_TYPE = "image/png"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png(name: str, data: bytes) -> npt.NDArray[np.generic]:
    if not data.startswith(PNG_SIGNATURE):
        raise MalformedArrayError(f"{name}: not a PNG file")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise MalformedArrayError(f"{name}: unreadable PNG")
    return np.asarray(image)


def _rgb_from_png(data: bytes) -> npt.NDArray[np.uint8]:
    image = _png("rgb", data)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ArraySpecMismatchError(
            f"rgb PNG must be 8-bit RGB, got {image.dtype} with shape {list(image.shape)}"
        )
    code = cv2.COLOR_BGR2RGB if image.shape[2] == 3 else cv2.COLOR_BGRA2RGB
    rgb: npt.NDArray[np.uint8] = np.ascontiguousarray(cv2.cvtColor(image, code), dtype=np.uint8)  # type: ignore[arg-type]
    return rgb


def _depth_from_png(data: bytes) -> npt.NDArray[np.float32]:
    image = _png("depth", data)
    if image.dtype != np.uint16 or image.ndim != 2:
        raise ArraySpecMismatchError(
            f"depth PNG must be 16-bit grayscale (millimetres), got {image.dtype} with shape "
            f"{list(image.shape)}"
        )
    return (image.astype(np.float32) * np.float32(DEPTH_PNG_M_PER_UNIT)).astype(np.float32)


def decode_part(channel: Channel, media_type: str, data: bytes) -> npt.NDArray[np.generic]:
    """One image part as the channel's array (typed 400/415/422 when it cannot be)."""
    if media_type == ARRAY_MEDIA_TYPE:
        return decode_array(data, CHANNEL_SPECS[channel], name=channel.value)
    if media_type == PNG_MEDIA_TYPE and channel == Channel.RGB:
        return _rgb_from_png(data)
    if media_type == PNG_MEDIA_TYPE and channel == Channel.DEPTH:
        return _depth_from_png(data)
    accepted = [ARRAY_MEDIA_TYPE] + ([PNG_MEDIA_TYPE] if channel != Channel.SEMANTIC else [])
    raise ObjnavError(
        AgentError.BAD_STEP_BODY,
        f"part {channel.value!r} must be {' or '.join(accepted)}, got {media_type or 'no content type'}",
        part=channel.value,
        accepted=accepted,
    )


def check_frame(
    arrays: Mapping[Channel, npt.NDArray[np.generic]], camera: Camera
) -> dict[str, npt.NDArray[np.generic]]:
    """The frame's channels, checked against the camera; depth with non-finite readings as 0.

    Returns
    -------
    dict of channel name -> array: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres,
    and ``semantic`` (H, W) int32 if given; H, W = ``camera.height_px``, ``camera.width_px``.
    """
    expected = (camera.height_px, camera.width_px)
    checked: dict[str, npt.NDArray[np.generic]] = {}
    for channel, array in arrays.items():
        if tuple(array.shape[:2]) != expected:
            raise ArraySpecMismatchError(
                f"{channel.value} is {array.shape[0]}x{array.shape[1]} (HxW) but the session's camera "
                f"is {expected[0]}x{expected[1]}",
                part=channel.value,
                shape=list(array.shape),
                expected_hw=list(expected),
            )
        checked[channel.value] = array
    depth = checked[Channel.DEPTH.value]
    finite = np.isfinite(depth)
    if np.any(depth[finite] < 0):
        raise ArraySpecMismatchError("depth has negative readings (metres; 0 means no reading)")
    if not finite.all():  # drivers mark missing readings with NaN or inf; the mapper's "none" is 0
        checked[Channel.DEPTH.value] = np.where(finite, depth, np.float32(0.0)).astype(np.float32)
    return checked
