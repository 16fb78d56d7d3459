"""Which torch device a service's models run on."""

from __future__ import annotations

import ctypes
import sys

CUDA_DRIVER_LIBRARY = "libcuda.so.1"


def cuda_driver_sees_a_gpu() -> bool:
    """True when the CUDA driver loads and counts at least one device, asked without torch.

    Importing a CUDA build of torch costs a process about 0.5 GB of memory; on a machine with no
    driver (this project's CPU machines) ``auto`` resolves to the CPU without paying it.
    """
    try:
        driver = ctypes.CDLL(CUDA_DRIVER_LIBRARY)
    except OSError:
        return False
    count = ctypes.c_int(0)
    try:
        return driver.cuInit(0) == 0 and driver.cuDeviceGetCount(ctypes.byref(count)) == 0 and count.value > 0
    except AttributeError:
        return False


def resolve_device(device: str) -> str:
    """``auto`` -> ``cuda:0`` when a GPU is usable, else ``cpu``; anything else passes through.

    torch is imported only here, when a service with models asks, and only where a CUDA driver
    sees a GPU (or torch is already imported).
    """
    if device != "auto":
        return device
    if "torch" not in sys.modules and not cuda_driver_sees_a_gpu():
        return "cpu"
    import torch

    return "cuda:0" if torch.cuda.is_available() else "cpu"
