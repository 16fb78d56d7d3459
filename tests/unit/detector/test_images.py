from __future__ import annotations

import io
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from objnav.contracts.detector import DetectorError
from objnav.errors import ObjnavError
from services.detector.core.images import decode_image

LIMIT = 1_000_000


def encode(image: Image.Image, fmt: str = "PNG") -> bytes:
    buf = io.BytesIO()
    image.save(buf, format=fmt)
    return buf.getvalue()


def rgb_image() -> np.ndarray:
    rgb = np.zeros((6, 8, 3), np.uint8)
    rgb[1:3, 2:5] = (200, 10, 30)
    return rgb


def code_of(data: bytes, media_type: str = "image/png", limit: int = LIMIT) -> str:
    with pytest.raises(ObjnavError) as info:
        decode_image(data, media_type, limit)
    return info.value.code


def test_png_round_trip_is_exact_and_needs_no_conversion() -> None:
    decoded = decode_image(encode(Image.fromarray(rgb_image())), "image/png", LIMIT)
    assert decoded.rgb.shape == (6, 8, 3) and decoded.rgb.dtype == np.uint8
    np.testing.assert_array_equal(decoded.rgb, rgb_image())
    assert decoded.notes == []


def test_jpeg_decodes_to_rgb() -> None:
    decoded = decode_image(encode(Image.fromarray(rgb_image()), "JPEG"), "image/jpeg", LIMIT)
    assert decoded.rgb.shape == (6, 8, 3)
    assert decoded.notes == []


@pytest.mark.parametrize(
    ("mode", "note"),
    [
        ("L", "converted L to RGB"),
        ("RGBA", "alpha channel dropped"),
        ("P", "converted P to RGB"),
        ("I;16", "16"),
        ("LA", "alpha"),
    ],
)
def test_other_modes_are_converted_and_noted(mode: str, note: str) -> None:
    image = Image.fromarray(rgb_image()).convert("RGBA" if mode in {"RGBA", "LA"} else "RGB")
    if mode == "I;16":
        image = Image.fromarray(np.arange(48, dtype=np.uint16).reshape(6, 8) * 1000)
    else:
        image = image.convert(mode)
    decoded = decode_image(encode(image), "image/png", LIMIT)
    assert decoded.rgb.shape == (6, 8, 3) and decoded.rgb.dtype == np.uint8
    assert any(note in n for n in decoded.notes), decoded.notes


def test_sixteen_bit_grayscale_keeps_its_contrast() -> None:
    gray16 = np.array([[0, 30000, 60000]], np.uint16)
    decoded = decode_image(encode(Image.fromarray(gray16)), "image/png", LIMIT)
    values = decoded.rgb[0, :, 0]
    assert values[0] == 0 and 120 <= values[1] <= 135 and values[2] == 255


def test_a_jpeg_sent_as_png_is_decoded_and_noted() -> None:
    decoded = decode_image(encode(Image.fromarray(rgb_image()), "JPEG"), "image/png", LIMIT)
    assert any("JPEG" in n for n in decoded.notes)


def test_text_is_not_an_image() -> None:
    assert code_of(b"hello, this is not a picture") == DetectorError.NOT_AN_IMAGE


def test_gif_is_refused_as_not_png_or_jpeg() -> None:
    assert code_of(encode(Image.fromarray(rgb_image()), "GIF")) == DetectorError.NOT_AN_IMAGE


def test_empty_body_is_an_empty_image() -> None:
    assert code_of(b"") == DetectorError.EMPTY_IMAGE


@pytest.mark.parametrize("fmt", ["PNG", "JPEG"])
def test_truncated_image_is_corrupt(fmt: str) -> None:
    noise = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    data = encode(Image.fromarray(noise), fmt)
    assert code_of(data[: len(data) // 2], f"image/{fmt.lower()}") == DetectorError.CORRUPT_IMAGE


def test_png_with_a_flipped_byte_in_its_pixels_is_corrupt() -> None:
    data = bytearray(encode(Image.fromarray(rgb_image())))
    idat = data.find(b"IDAT")
    data[idat + 8] ^= 0xFF  # breaks the zlib stream / its CRC
    assert code_of(bytes(data)) in {DetectorError.CORRUPT_IMAGE, DetectorError.NOT_AN_IMAGE}


def test_huge_image_is_refused_before_decoding() -> None:
    data = encode(Image.new("L", (2000, 1000)))  # 2 Mpx of zeros compress to a few kB
    assert len(data) < 50_000
    assert code_of(data, limit=LIMIT) == DetectorError.IMAGE_TOO_LARGE


def png_with_header(width_px: int, height_px: int) -> bytes:
    def chunk(kind: bytes, payload: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + payload))
        return struct.pack(">I", len(payload)) + kind + payload + crc

    ihdr = struct.pack(">IIBBBBB", width_px, height_px, 8, 2, 0, 0, 0)
    body = chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b"")
    return b"\x89PNG\r\n\x1a\n" + body


@pytest.mark.parametrize(("width_px", "height_px"), [(0, 5), (7, 0)])
def test_zero_size_png_is_an_empty_image(width_px: int, height_px: int) -> None:
    assert code_of(png_with_header(width_px, height_px)) == DetectorError.EMPTY_IMAGE


def test_gigantic_png_header_is_too_large_without_decoding() -> None:
    assert code_of(png_with_header(100_000, 100_000)) == DetectorError.IMAGE_TOO_LARGE


def test_unknown_bodies_are_refused_even_after_ultralytics_patched_pil() -> None:
    # ultralytics replaces Image.open with one that pip-installs a HEIF plugin on unknown input.
    from services.detector.core.yolo import import_ultralytics

    import_ultralytics()
    assert code_of(b"GIF89a....") == DetectorError.NOT_AN_IMAGE
    assert code_of(b"\x89PNG\r\n\x1a\n" + b"\x00" * 8) == DetectorError.CORRUPT_IMAGE
