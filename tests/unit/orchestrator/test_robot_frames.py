"""A robot's frame parts: PNG and encoded arrays decoded, checked against the camera."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from objnav.contracts.common import Camera
from objnav.contracts.frames import Channel
from objnav.encoding import ARRAY_MEDIA_TYPE, encode_array
from objnav.errors import ObjnavError
from services.orchestrator.robot_frames import PNG_MEDIA_TYPE, check_frame, decode_part

CAMERA = Camera(width_px=8, height_px=6)


def _png(image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", image)
    assert ok
    return data.tobytes()


def test_png_parts_are_rgb_order_and_millimetres() -> None:
    rgb = np.zeros((6, 8, 3), np.uint8)
    rgb[..., 0] = 200  # red
    decoded = decode_part(Channel.RGB, PNG_MEDIA_TYPE, _png(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)))
    assert decoded.dtype == np.uint8 and (decoded[..., 0] == 200).all() and (decoded[..., 2] == 0).all()
    depth_mm = np.full((6, 8), 1500, np.uint16)
    depth = decode_part(Channel.DEPTH, PNG_MEDIA_TYPE, _png(depth_mm))
    assert depth.dtype == np.float32 and np.allclose(depth, 1.5)


def test_missing_depth_readings_become_zero_and_negative_ones_are_refused() -> None:
    rgb = np.zeros((6, 8, 3), np.uint8)
    depth = np.ones((6, 8), np.float32)
    depth[0, 0], depth[1, 1] = np.nan, np.inf
    checked = check_frame({Channel.RGB: rgb, Channel.DEPTH: depth}, CAMERA)
    assert checked["depth"][0, 0] == 0.0 and checked["depth"][1, 1] == 0.0 and checked["depth"][2, 2] == 1.0
    depth[3, 3] = -0.1
    with pytest.raises(ObjnavError) as info:
        check_frame({Channel.RGB: rgb, Channel.DEPTH: depth}, CAMERA)
    assert info.value.code == "ARRAY_SPEC_MISMATCH"


@pytest.mark.parametrize(
    ("channel", "media_type", "data", "code"),
    [
        (Channel.RGB, ARRAY_MEDIA_TYPE, encode_array(np.zeros((6, 8), np.uint8)), "ARRAY_SPEC_MISMATCH"),
        (Channel.DEPTH, ARRAY_MEDIA_TYPE, encode_array(np.zeros((6, 8), np.float64)), "ARRAY_SPEC_MISMATCH"),
        (Channel.DEPTH, PNG_MEDIA_TYPE, _png(np.zeros((6, 8), np.uint8)), "ARRAY_SPEC_MISMATCH"),
        (Channel.RGB, PNG_MEDIA_TYPE, b"\x89PNG\r\n\x1a\nbroken", "MALFORMED_ARRAY"),
        (Channel.SEMANTIC, PNG_MEDIA_TYPE, b"", "BAD_STEP_BODY"),
        (Channel.RGB, "image/jpeg", b"", "BAD_STEP_BODY"),
    ],
)
def test_bad_parts_are_typed(channel: Channel, media_type: str, data: bytes, code: str) -> None:
    with pytest.raises(ObjnavError) as info:
        decode_part(channel, media_type, data)
    assert info.value.code == code


def test_a_frame_of_another_size_than_the_camera_is_refused() -> None:
    with pytest.raises(ObjnavError) as info:
        check_frame(
            {Channel.RGB: np.zeros((6, 9, 3), np.uint8), Channel.DEPTH: np.ones((6, 8), np.float32)}, CAMERA
        )
    assert info.value.status == 422 and "6x9" in info.value.message
