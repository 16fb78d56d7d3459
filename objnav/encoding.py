"""Compact, self-describing binary encoding of numpy arrays (never pickle).

Layout of one encoded array::

    b"ONAR" | u8 version | u8 codec | u16 header_len (LE) | header (JSON, UTF-8) | payload

The header is ``{"dtype": "<f4", "shape": [480, 640], "nbytes": 1228800}``;
the payload is the C-ordered raw bytes, compressed with LZ4 (frame format) when
``codec == 1``. Decoding checks the magic, version, codec, that the dtype is one
of :data:`ALLOWED_DTYPES`, that ``nbytes == prod(shape) * itemsize`` and that
the payload decompresses to exactly ``nbytes``; anything else raises
:class:`~objnav.errors.MalformedArrayError`.

Untrusted bodies cannot make a decoder allocate what the header claims: the header
alone is checked against the receiver's :class:`ArraySpec` (dtype, fixed axes, the
largest free axis) and against a cap on the decoded size (``max_nbytes``, 413 beyond)
before a byte is decompressed, and the decompressor never produces more than that.

On HTTP an encoded array travels as a body of type :data:`ARRAY_MEDIA_TYPE`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from enum import IntEnum

import lz4.frame
import numpy as np
import numpy.typing as npt

from objnav.errors import ArraySpecMismatchError, CommonError, MalformedArrayError, ObjnavError

MAGIC = b"ONAR"
VERSION = 1
ARRAY_MEDIA_TYPE = "application/x-objnav-array"
_PREFIX = struct.Struct("<4sBBH")
MAX_NDIM = 4
MAX_HEADER_BYTES = 1024
DEFAULT_MAX_DECODED_BYTES = 256 * 1024 * 1024
"""Cap on one decoded array when the caller names none (arrays read back from Redis)."""

ALLOWED_DTYPES: frozenset[str] = frozenset(
    np.dtype(name).str
    for name in ("bool", "uint8", "uint16", "int16", "int32", "uint32", "int64", "float32", "float64")
)


class Codec(IntEnum):
    RAW = 0
    LZ4 = 1


@dataclass(frozen=True)
class ArraySpec:
    """What a receiver expects: a dtype and a shape (``None`` for a free axis, at most
    ``max_side`` long when given)."""

    dtype: str
    shape: tuple[int | None, ...]
    max_side: int | None = None

    def check(self, array: npt.NDArray[np.generic], name: str = "array") -> None:
        self.check_header(array.dtype, tuple(array.shape), name)

    def check_header(self, dtype: np.dtype[np.generic], shape: tuple[int, ...], name: str = "array") -> None:
        """The check of :meth:`check` on a dtype and shape alone (before any decoding)."""
        if dtype != np.dtype(self.dtype):
            raise ArraySpecMismatchError(
                f"{name} must have dtype {np.dtype(self.dtype).name}, got {dtype.name}",
                expected_dtype=np.dtype(self.dtype).name,
                dtype=dtype.name,
            )
        ok = len(shape) == len(self.shape) and all(
            (got <= self.max_side if self.max_side is not None else True) if want is None else want == got
            for want, got in zip(self.shape, shape, strict=False)
        )
        if not ok:
            limit = f" (free axes at most {self.max_side})" if self.max_side is not None else ""
            raise ArraySpecMismatchError(
                f"{name} must have shape {_fmt_shape(self.shape)}{limit}, got {tuple(shape)}",
                expected_shape=list(self.shape),
                shape=list(shape),
            )


@dataclass(frozen=True)
class ArrayHeader:
    """What an encoded array says about itself, read without decompressing anything."""

    dtype: np.dtype[np.generic]
    shape: tuple[int, ...]
    nbytes: int
    codec: Codec
    payload_offset: int


def _fmt_shape(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"


def encode_array(array: npt.NDArray[np.generic], codec: Codec = Codec.LZ4) -> bytes:
    """Encode ``array`` (any allowed dtype, up to 4 dimensions)."""
    arr = np.require(array, requirements="C")  # ascontiguousarray would turn 0-d into 1-d
    if arr.dtype.str not in ALLOWED_DTYPES and arr.dtype.newbyteorder("<").str in ALLOWED_DTYPES:
        arr = arr.astype(arr.dtype.newbyteorder("<"))
    if arr.dtype.str not in ALLOWED_DTYPES:
        raise MalformedArrayError(f"dtype {arr.dtype} cannot be encoded", dtype=str(arr.dtype))
    if arr.ndim > MAX_NDIM:
        raise MalformedArrayError(f"at most {MAX_NDIM} dimensions, got {arr.ndim}")
    raw = arr.tobytes()
    payload = lz4.frame.compress(raw) if codec == Codec.LZ4 else raw
    header = json.dumps(
        {"dtype": arr.dtype.str, "shape": list(arr.shape), "nbytes": len(raw)},
        separators=(",", ":"),
    ).encode()
    return _PREFIX.pack(MAGIC, VERSION, int(codec), len(header)) + header + payload


def read_header(data: bytes, name: str = "array") -> ArrayHeader:
    """Check the prefix and header of an encoded array (cheap: no decompression)."""
    if len(data) < _PREFIX.size:
        raise MalformedArrayError(f"{name}: {len(data)} bytes is too short for an array header")
    magic, version, codec_id, header_len = _PREFIX.unpack_from(data)
    if magic != MAGIC:
        raise MalformedArrayError(f"{name}: not an objnav array (bad magic {magic!r})")
    if version != VERSION:
        raise MalformedArrayError(f"{name}: unsupported encoding version {version}")
    if codec_id not in {c.value for c in Codec}:
        raise MalformedArrayError(f"{name}: unknown codec {codec_id}")
    if header_len > MAX_HEADER_BYTES or _PREFIX.size + header_len > len(data):
        raise MalformedArrayError(f"{name}: truncated header")
    dtype, shape, nbytes = _parse_header(data[_PREFIX.size : _PREFIX.size + header_len], name)
    return ArrayHeader(dtype, shape, nbytes, Codec(codec_id), _PREFIX.size + header_len)


def decode_array(
    data: bytes,
    spec: ArraySpec | None = None,
    name: str = "array",
    max_nbytes: int = DEFAULT_MAX_DECODED_BYTES,
    writable: bool = False,
) -> npt.NDArray[np.generic]:
    """Decode bytes made by :func:`encode_array`; check them against ``spec`` if given.

    The header is checked against ``spec`` and ``max_nbytes`` (413 PAYLOAD_TOO_LARGE beyond)
    before the payload is decompressed. ``writable``: the array owns a writable buffer (the
    decompressor writes into it), so a caller that changes it needs no copy; else it is a
    read-only view of an immutable buffer."""
    header = read_header(data, name)
    if spec is not None:
        spec.check_header(header.dtype, header.shape, name)
    _check_cap(header, max_nbytes, name)
    payload = memoryview(data)[header.payload_offset :]
    raw = _decompress(payload, header.codec, header.nbytes, name, writable)
    return np.frombuffer(raw, dtype=header.dtype).reshape(header.shape)


CHECK_CHUNK_BYTES = 1024 * 1024


def check_encoded(
    data: bytes,
    spec: ArraySpec | None = None,
    name: str = "array",
    max_nbytes: int = DEFAULT_MAX_DECODED_BYTES,
) -> ArrayHeader:
    """Every check of :func:`decode_array` without keeping the decoded array: the payload is
    decompressed in pieces of :data:`CHECK_CHUNK_BYTES` and only counted, so a receiver that
    stores the body as it came (frames) holds one copy of it, never the decoded size."""
    header = read_header(data, name)
    if spec is not None:
        spec.check_header(header.dtype, header.shape, name)
    _check_cap(header, max_nbytes, name)
    payload = memoryview(data)[header.payload_offset :]
    if header.codec == Codec.RAW:
        got = len(payload)
    else:
        try:
            decompressor = lz4.frame.LZ4FrameDecompressor()
            got = len(decompressor.decompress(payload, max_length=CHECK_CHUNK_BYTES))
            while not decompressor.eof and not decompressor.needs_input and got <= header.nbytes:
                got += len(decompressor.decompress(b"", max_length=CHECK_CHUNK_BYTES))
        except RuntimeError as exc:
            raise MalformedArrayError(f"{name}: corrupt compressed payload ({exc})") from None
        if not decompressor.eof and got <= header.nbytes:
            raise MalformedArrayError(
                f"{name}: truncated payload ({got} of {header.nbytes} bytes decompressed)"
            )
    if got != header.nbytes:
        raise MalformedArrayError(f"{name}: payload holds {got} bytes, header says {header.nbytes}")
    return header


def _check_cap(header: ArrayHeader, max_nbytes: int, name: str) -> None:
    if header.nbytes > max_nbytes:
        raise ObjnavError(
            CommonError.PAYLOAD_TOO_LARGE,
            f"{name}: the decoded array would be {header.nbytes} bytes, over the limit of {max_nbytes}",
            nbytes=header.nbytes,
            limit_bytes=max_nbytes,
        )


def _parse_header(blob: bytes, name: str) -> tuple[np.dtype[np.generic], tuple[int, ...], int]:
    try:
        header = json.loads(blob.decode())
        dtype = np.dtype(str(header["dtype"]))
        shape = tuple(int(s) for s in header["shape"])
        nbytes = int(header["nbytes"])
    except (ValueError, KeyError, TypeError, UnicodeDecodeError, OverflowError) as exc:
        raise MalformedArrayError(f"{name}: unreadable header ({exc})") from None
    if dtype.str not in ALLOWED_DTYPES:
        raise MalformedArrayError(f"{name}: dtype {dtype} is not allowed", dtype=str(dtype))
    if len(shape) > MAX_NDIM or any(s < 0 for s in shape):
        raise MalformedArrayError(f"{name}: invalid shape {list(shape)}")
    needed = math.prod(shape) * dtype.itemsize  # Python ints: no overflow on [2**31, 2**31]
    if needed != nbytes:
        raise MalformedArrayError(
            f"{name}: header says {nbytes} bytes but shape {list(shape)} of {dtype.name} needs {needed}"
        )
    return dtype, shape, nbytes


def _decompress(
    payload: memoryview, codec: Codec, nbytes: int, name: str, writable: bool = False
) -> bytes | bytearray:
    raw: bytes | bytearray
    if codec == Codec.RAW:
        raw = bytearray(payload) if writable else bytes(payload)
    else:
        try:
            decompressor = lz4.frame.LZ4FrameDecompressor(return_bytearray=writable)
            raw = decompressor.decompress(payload, max_length=nbytes + 1)
            complete = decompressor.eof
        except RuntimeError as exc:
            raise MalformedArrayError(f"{name}: corrupt compressed payload ({exc})") from None
        if not complete and len(raw) <= nbytes:
            raise MalformedArrayError(
                f"{name}: truncated payload ({len(raw)} of {nbytes} bytes decompressed)"
            )
    if len(raw) != nbytes:
        raise MalformedArrayError(f"{name}: payload holds {len(raw)} bytes, header says {nbytes}")
    return raw
