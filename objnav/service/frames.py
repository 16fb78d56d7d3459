"""``/v1/frames``: put and get frame channels as binary arrays (robots, recorded data)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response

from objnav import keys
from objnav.contracts.common import ErrorResponse
from objnav.contracts.frames import CHANNEL_SPECS, MAX_FRAME_SIDE_PX, Channel, FrameInfo
from objnav.encoding import ARRAY_MEDIA_TYPE, encode_array, read_header
from objnav.errors import ArraySpecMismatchError
from objnav.service.deps import FrameIdPath, StoreDep, read_encoded_array_body
from objnav.store import Store

router = APIRouter(prefix="/v1/frames", tags=["frames"])
FRAME_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorResponse} for code in (400, 404, 409, 413, 415, 422, 503)
}


def _shapes(store: Store, key: str) -> dict[str, list[int]]:
    fields = store.get_frame_fields(key)
    return {
        name: list(read_header(blob, name=name).shape)  # the header alone: nothing decompressed
        for name, blob in fields.items()
        if name in CHANNEL_SPECS
    }


@router.put("/{frame_id}/{channel}", response_model=FrameInfo, status_code=201, responses=FRAME_ERRORS)
async def put_channel(
    frame_id: FrameIdPath, channel: Channel, request: Request, store: StoreDep
) -> FrameInfo:
    """Store one channel of a frame (body: an encoded array of the channel's dtype). Channels are
    write-once: a channel the frame already has is a 409 CONFLICT."""
    key = keys.frame(frame_id)
    # Checked in full (header, spec, decoded size, payload) but stored as it came: the service
    # never holds the decoded array, so a compressed bomb within the caps costs one body's memory.
    blob, header = await read_encoded_array_body(request, CHANNEL_SPECS[channel], name=channel.value)
    height_px, width_px = header.shape[:2]
    if not (0 < height_px <= MAX_FRAME_SIDE_PX and 0 < width_px <= MAX_FRAME_SIDE_PX):
        raise ArraySpecMismatchError(
            f"{channel.value}: image sides must be 1..{MAX_FRAME_SIDE_PX} px, got {height_px}x{width_px}"
        )
    shapes = _shapes(store, key)
    for other, shape in shapes.items():
        if other != channel.value and tuple(shape[:2]) != (height_px, width_px):
            raise ArraySpecMismatchError(
                f"{channel.value} is {height_px}x{width_px} but {other} of this frame is "
                f"{shape[0]}x{shape[1]}",
            )
    store.put_frame_channel_encoded(key, channel.value, blob)
    shapes[channel.value] = list(header.shape)
    return FrameInfo(frame_key=key, channels=shapes)


@router.get("/{frame_id}", response_model=FrameInfo)
def get_frame(frame_id: FrameIdPath, store: StoreDep) -> FrameInfo:
    key = keys.frame(frame_id)
    store.get_frame_meta(key)  # 404 when absent
    return FrameInfo(frame_key=key, channels=_shapes(store, key))


@router.get("/{frame_id}/{channel}", response_class=Response)
def get_channel(frame_id: FrameIdPath, channel: Channel, store: StoreDep) -> Response:
    """One channel as an encoded array (``application/x-objnav-array``)."""
    array = store.get_frame(keys.frame(frame_id), [channel.value])[channel.value]
    return Response(encode_array(array), media_type=ARRAY_MEDIA_TYPE)
