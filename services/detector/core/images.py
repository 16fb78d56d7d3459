"""Decode uploaded PNG/JPEG bodies into RGB arrays, refusing bad input with typed errors."""

from __future__ import annotations

import io
import struct
import warnings
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageFile, JpegImagePlugin, PngImagePlugin

from objnav.contracts.detector import DetectorError
from objnav.errors import ObjnavError

IMAGE_MEDIA_TYPES: dict[str, str] = {"image/png": "PNG", "image/jpeg": "JPEG", "image/jpg": "JPEG"}
"""Accepted ``Content-Type`` values and the PIL format each announces."""

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
JPEG_SIGNATURE = b"\xff\xd8\xff"
_EIGHT_BIT_MODES = {"RGB", "RGBA", "RGBX", "L", "LA", "P", "PA", "1", "CMYK", "YCbCr", "LAB", "HSV"}


@dataclass(frozen=True)
class DecodedImage:
    """``rgb``: (H, W, 3) uint8. ``notes``: conversions applied, for the response."""

    rgb: npt.NDArray[np.uint8]
    notes: list[str] = field(default_factory=list)


def check_size(height_px: int, width_px: int, max_pixels: int) -> None:
    """Zero-size images are EMPTY_IMAGE (422); more than ``max_pixels`` is IMAGE_TOO_LARGE (413)."""
    if height_px <= 0 or width_px <= 0:
        raise ObjnavError(
            DetectorError.EMPTY_IMAGE, f"image is {width_px}x{height_px} px: nothing to detect",
            width_px=width_px, height_px=height_px,
        )
    if height_px * width_px > max_pixels:
        raise ObjnavError(
            DetectorError.IMAGE_TOO_LARGE,
            f"image of {width_px}x{height_px} px exceeds the limit of {max_pixels} pixels",
            width_px=width_px, height_px=height_px, max_pixels=max_pixels,
        )


def decode_image(data: bytes, media_type: str, max_pixels: int) -> DecodedImage:
    """Decode a PNG or JPEG body into RGB.

    The size is checked from the header before any pixel is decoded, so a
    decompression bomb costs nothing. Grayscale, palette, RGBA, CMYK and 16-bit
    images are converted to 8-bit RGB and each conversion is noted.
    """
    if not data:
        raise ObjnavError(DetectorError.EMPTY_IMAGE, "empty request body: send a PNG or JPEG image")
    notes: list[str] = []
    # The format plugins are called directly, not Image.open: ultralytics patches Image.open to
    # pip-install a HEIF plugin whenever a body is not recognised, and only PNG/JPEG are wanted.
    if data.startswith(PNG_SIGNATURE):
        plugin: type[ImageFile.ImageFile] = PngImagePlugin.PngImageFile
    elif data.startswith(JPEG_SIGNATURE):
        plugin = JpegImagePlugin.JpegImageFile
    else:
        raise ObjnavError(
            DetectorError.NOT_AN_IMAGE, "body is neither a PNG nor a JPEG image (unknown signature)",
            media_type=media_type,
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            image = plugin(io.BytesIO(data))
    except (OSError, SyntaxError, ValueError, struct.error, EOFError) as exc:
        header = _png_header_size(data)
        if header is not None:
            check_size(header[1], header[0], max_pixels)  # PIL refuses 0 x N PNGs at open
        raise ObjnavError(
            DetectorError.CORRUPT_IMAGE, f"{plugin.format} header is corrupt or truncated: {exc}",
            format=plugin.format,
        ) from None
    declared = IMAGE_MEDIA_TYPES.get(media_type)
    if declared is not None and declared != image.format:
        notes.append(f"body is {image.format} although Content-Type said {media_type}")
    width_px, height_px = image.size
    check_size(height_px, width_px, max_pixels)
    try:
        image.load()
    except (OSError, SyntaxError, ValueError, EOFError, struct.error) as exc:
        raise ObjnavError(
            DetectorError.CORRUPT_IMAGE, f"{image.format} image is corrupt or truncated: {exc}",
            format=image.format,
        ) from None
    return DecodedImage(_to_rgb(image, notes), notes)


def _png_header_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR chunk, or None if the body does not start like a PNG."""
    if len(data) < 24 or not data.startswith(PNG_SIGNATURE) or data[12:16] != b"IHDR":
        return None
    width_px, height_px = struct.unpack(">II", data[16:24])
    return int(width_px), int(height_px)


def _to_rgb(image: Image.Image, notes: list[str]) -> npt.NDArray[np.uint8]:
    mode = image.mode
    if mode == "RGB":
        return np.asarray(image, dtype=np.uint8)
    if mode in _EIGHT_BIT_MODES:
        if mode in {"RGBA", "LA", "PA"} or (mode == "P" and "transparency" in image.info):
            notes.append(f"converted {mode} to RGB (alpha channel dropped)")
        else:
            notes.append(f"converted {mode} to RGB")
        return np.asarray(image.convert("RGB"), dtype=np.uint8)
    # 16-bit and 32-bit grayscale ("I;16", "I", "F"): PIL's convert clips them, so scale to 8 bits.
    values = np.asarray(image).astype(np.float64)
    top = float(values.max()) if values.size else 0.0
    scale = 255.0 / top if top > 255.0 else 1.0
    gray = np.clip(values * scale, 0, 255).astype(np.uint8)
    notes.append(f"converted {mode} grayscale to 8-bit RGB")
    return np.repeat(gray[:, :, None], 3, axis=2)
