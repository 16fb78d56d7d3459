"""Array encoding: exact round trips, and typed errors for every kind of bad payload."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from objnav.encoding import ArraySpec, Codec, check_encoded, decode_array, encode_array, read_header
from objnav.errors import ArraySpecMismatchError, CommonError, MalformedArrayError, ObjnavError

CASES = [
    np.random.default_rng(0).random((480, 640), dtype=np.float32),
    np.random.default_rng(1).integers(0, 255, (480, 640, 3), dtype=np.uint8),
    np.random.default_rng(2).random((960, 960)) > 0.7,
    np.arange(12, dtype=np.int32).reshape(3, 4),
    np.zeros((0, 5), dtype=np.float32),
    np.array(3.5, dtype=np.float64),
    np.ones((2, 3, 4, 5), dtype=np.uint16),
]


@pytest.mark.parametrize("array", CASES, ids=lambda a: f"{a.dtype}{list(a.shape)}")
@pytest.mark.parametrize("codec", list(Codec))
def test_round_trip_is_exact(array: np.ndarray, codec: Codec) -> None:
    decoded = decode_array(encode_array(array, codec))
    assert decoded.dtype == array.dtype
    assert decoded.shape == array.shape
    np.testing.assert_array_equal(decoded, array)


def test_non_contiguous_and_big_endian_inputs_round_trip() -> None:
    base = np.arange(24, dtype=">f4").reshape(4, 6)
    view = base[:, ::2]
    decoded = decode_array(encode_array(view))
    np.testing.assert_array_equal(decoded, view.astype("<f4"))


def test_compression_shrinks_a_sparse_map() -> None:
    grid = np.zeros((960, 960), dtype=np.uint8)
    grid[400:500, 400:500] = 1
    assert len(encode_array(grid)) < grid.nbytes / 20


def test_object_arrays_are_refused() -> None:
    with pytest.raises(MalformedArrayError):
        encode_array(np.array([{"a": 1}], dtype=object))


def _rewrite_header(blob: bytes, **changes: object) -> bytes:
    magic, version, codec, header_len = struct.unpack_from("<4sBBH", blob)
    header = json.loads(blob[8 : 8 + header_len])
    header.update(changes)
    new = json.dumps(header).encode()
    return struct.pack("<4sBBH", magic, version, codec, len(new)) + new + blob[8 + header_len :]


@pytest.mark.parametrize(
    "corrupt",
    [
        lambda b: b[:5],  # shorter than the prefix
        lambda b: b"XXXX" + b[4:],  # bad magic
        lambda b: b[:4] + bytes([9]) + b[5:],  # unknown version
        lambda b: b[:5] + bytes([7]) + b[6:],  # unknown codec
        lambda b: b[:12],  # truncated header
        lambda b: b[: len(b) // 2],  # truncated payload
        lambda b: b[:-1] + bytes([b[-1] ^ 0xFF]),  # corrupted payload
        lambda b: _rewrite_header(b, shape=[10, 10]),  # shape does not match nbytes
        lambda b: _rewrite_header(b, dtype="|O"),  # pickle-capable dtype
        lambda b: _rewrite_header(b, nbytes=4),  # payload longer than declared
        lambda b: b[:8] + b"{not json" + b[17:],
    ],
)
def test_bad_payloads_raise_malformed_array(corrupt: object) -> None:
    blob = encode_array(np.random.default_rng(3).random((32, 48), dtype=np.float32))
    for check in (decode_array, check_encoded):  # the streaming check refuses the same payloads
        with pytest.raises(MalformedArrayError) as info:
            check(corrupt(blob))  # type: ignore[operator]
        assert info.value.code == CommonError.MALFORMED_ARRAY
        assert info.value.status == 400


@pytest.mark.parametrize("codec", list(Codec))
def test_check_encoded_accepts_what_decode_accepts_and_returns_the_header(codec: Codec) -> None:
    array = np.random.default_rng(4).random((700, 900), dtype=np.float32)  # > one check chunk
    header = check_encoded(encode_array(array, codec), ArraySpec("float32", (None, None)))
    assert (header.shape, header.dtype, header.nbytes) == ((700, 900), np.dtype("float32"), array.nbytes)


@pytest.mark.parametrize("check", [decode_array, check_encoded])
def test_the_decoded_size_cap_is_applied_on_the_header_before_decompression(check: object) -> None:
    bomb = encode_array(np.zeros((2000, 2000), np.float32))  # 16 MB of zeros in about 63 kB
    with pytest.raises(ObjnavError) as info:
        check(bomb, max_nbytes=1_000_000)  # type: ignore[operator]
    assert (info.value.code, info.value.status) == (CommonError.PAYLOAD_TOO_LARGE, 413)
    forged = _rewrite_header(bomb, shape=[2**31, 2**31], nbytes=4 * 2**62)  # no OverflowError
    with pytest.raises(ObjnavError) as info:
        check(forged)  # type: ignore[operator]
    assert info.value.status == 413


def test_a_side_limit_of_the_spec_is_checked_on_the_header() -> None:
    spec = ArraySpec("float32", (None, None), max_side=100)
    forged = _rewrite_header(encode_array(np.zeros((4, 4), np.float32)), shape=[101, 4], nbytes=101 * 16)
    with pytest.raises(ArraySpecMismatchError, match="at most 100"):
        decode_array(forged, spec)
    assert read_header(forged).shape == (101, 4)


def test_spec_checks_dtype_and_shape_with_free_axes() -> None:
    rgb = np.zeros((120, 160, 3), dtype=np.uint8)
    spec = ArraySpec("uint8", (None, None, 3))
    decode_array(encode_array(rgb), spec)
    with pytest.raises(ArraySpecMismatchError, match="dtype uint8"):
        decode_array(encode_array(rgb.astype(np.float32)), spec)
    with pytest.raises(ArraySpecMismatchError, match=r"shape \(\*, \*, 3\)"):
        decode_array(encode_array(rgb[..., :2]), spec)
