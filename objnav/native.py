"""Native libraries: a load-order guard, and glibc's malloc tuned for services.

Mesa's llvmpipe (behind pybullet's EGL renderer) and triton (imported by torch's
compiler stack, e.g. through torchvision) each bring their own LLVM. If the EGL plugin
loads first, importing triton later crashes the process with a segmentation fault;
the other order works. Call :func:`preload_before_egl` before loading the EGL plugin in
any process that may also import torch.

:func:`keep_freed_memory` tunes glibc's malloc so that a service's worker threads reuse the
memory of the last request's frames and maps instead of faulting fresh pages in.
"""

from __future__ import annotations

import ctypes
import importlib
import importlib.util


def preload_before_egl() -> bool:
    """Import triton now if it is installed; return whether it was."""
    if importlib.util.find_spec("triton") is None:
        return False
    importlib.import_module("triton")
    return True


M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
"""glibc's ``mallopt`` parameters (malloc.h)."""
MAX_MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
"""glibc refuses a larger mmap threshold on 64-bit (HEAP_MAX_SIZE / 2)."""


def keep_freed_memory(mmap_threshold_bytes: int, trim_threshold_bytes: int) -> bool:
    """Let glibc's malloc keep freed memory for the next allocation instead of returning it.

    By default glibc serves each block over its mmap threshold (at most a few MB once it has
    adapted) with fresh pages, and gives a thread's freed heap back to the system once more
    than twice that is free at its top. A service handles each request on a worker thread that
    allocates frames and maps of 1-8 MB and frees them at the end, so every request faulted
    its pages in again (measured: 2,368 page faults per call on a worker thread, 0.4 with this;
    the sim's copy of a rendered frame 2.2 ms against 0.3 ms). Blocks under
    ``mmap_threshold_bytes`` then come from the heap, and up to ``trim_threshold_bytes`` free at
    its top is kept. Returns whether both were set: False with a 0 (glibc's adaptive defaults
    stay) or off glibc."""
    if mmap_threshold_bytes <= 0 or trim_threshold_bytes <= 0:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to tune
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    mmap_set: bool = mallopt(M_MMAP_THRESHOLD, min(mmap_threshold_bytes, MAX_MMAP_THRESHOLD_BYTES)) == 1
    trim_set: bool = mallopt(M_TRIM_THRESHOLD, trim_threshold_bytes) == 1
    return mmap_set and trim_set
