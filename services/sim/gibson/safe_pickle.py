"""Read SemExp's ``*_info.pbz2`` (a bz2-compressed pickle) without trusting it.

The unpickler resolves exactly the globals numpy needs to rebuild plain arrays
(``numpy.core.multiarray._reconstruct`` / ``numpy._core.multiarray._reconstruct``,
``numpy.ndarray``, ``numpy.dtype``), each wrapped so that it cannot build object
arrays or ndarray subclasses; any other global, and persistent ids, are refused with
:attr:`~objnav.contracts.gibson.GibsonError.GIBSON_FOREIGN_GLOBAL`. The decompressed
stream is capped (a bz2 bomb fails typed instead of filling memory).
"""

from __future__ import annotations

import bz2
import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from objnav.contracts.gibson import GibsonError
from objnav.errors import ObjnavError

try:  # numpy >= 2
    from numpy._core.multiarray import _reconstruct as _np_reconstruct
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core.multiarray import _reconstruct as _np_reconstruct  # type: ignore[no-redef]

MAX_DECOMPRESSED_BYTES = 4 * 1024**3
"""SemExp's train file is 334 MB decompressed; anything past this is refused."""
RECONSTRUCT_NAMES = {("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct")}


def _invalid(path: Path, message: str, code: GibsonError = GibsonError.GIBSON_FILE_INVALID) -> ObjnavError:
    return ObjnavError(code, f"{path.name}: {message}", file=str(path))


def _plain_dtype(*args: Any) -> np.dtype[Any]:
    dtype: np.dtype[Any] = np.dtype(*args)
    if dtype.hasobject:
        raise pickle.UnpicklingError(f"object dtype {dtype!r} refused")
    return dtype


def _reconstruct(subtype: Any, shape: Any, dtype: Any) -> np.ndarray:
    if subtype is not np.ndarray:
        raise pickle.UnpicklingError(f"array subtype {subtype!r} refused")
    array = _np_reconstruct(np.ndarray, shape, _plain_dtype(dtype))
    assert isinstance(array, np.ndarray)
    return array


class ForeignGlobal(pickle.UnpicklingError):
    def __init__(self, module: str, name: str) -> None:
        super().__init__(f"{module}.{name}")
        self.module, self.name = module, name


class NumpyOnlyUnpickler(pickle.Unpickler):
    """An unpickler that can rebuild numpy arrays and builtin containers, nothing else."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in RECONSTRUCT_NAMES:
            return _reconstruct
        if (module, name) == ("numpy", "ndarray"):
            return np.ndarray
        if (module, name) == ("numpy", "dtype"):
            return _plain_dtype
        raise ForeignGlobal(module, name)

    def persistent_load(self, pid: Any) -> Any:
        raise pickle.UnpicklingError("persistent ids refused")


class _Capped(io.RawIOBase):
    """A read-only stream that fails once more than ``limit`` bytes have been read."""

    def __init__(self, inner: Any, limit: int) -> None:
        self.inner, self.limit, self.count = inner, limit, 0

    def readable(self) -> bool:
        return True

    def _seen(self, data: bytes) -> bytes:
        self.count += len(data)
        if self.count > self.limit:
            raise OverflowError(f"decompressed stream exceeds {self.limit} bytes")
        return data

    def read(self, size: int | None = -1) -> bytes:
        return self._seen(self.inner.read(size))

    def readline(self, size: int | None = -1) -> bytes:
        return self._seen(self.inner.readline(size))

    def readinto(self, buffer: Any) -> int:
        data = self.read(len(buffer))
        buffer[: len(data)] = data
        return len(data)


def load_bz2_pickle(path: Path, max_bytes: int = MAX_DECOMPRESSED_BYTES) -> Any:
    """The object pickled in a bz2 file, built by :class:`NumpyOnlyUnpickler`; typed errors."""
    try:
        with bz2.open(path, "rb") as raw:
            return NumpyOnlyUnpickler(_Capped(raw, max_bytes)).load()
    except ForeignGlobal as exc:
        raise ObjnavError(
            GibsonError.GIBSON_FOREIGN_GLOBAL,
            f"{path.name}: the pickle names {exc.module}.{exc.name}; only numpy array "
            "reconstruction is allowed",
            file=str(path),
            module=exc.module,
            name=exc.name,
        ) from None
    except FileNotFoundError:
        raise _invalid(path, "no such file") from None
    except OverflowError as exc:
        raise _invalid(path, str(exc)) from None
    except EOFError as exc:
        raise _invalid(path, f"truncated ({exc or 'ran out of input'})") from None
    except (
        OSError,
        pickle.UnpicklingError,
        ValueError,
        TypeError,
        KeyError,
        IndexError,
        AttributeError,
        MemoryError,
        RecursionError,
        UnicodeDecodeError,
    ) as exc:
        raise _invalid(path, f"not a readable bz2 pickle: {type(exc).__name__}: {exc}") from None
