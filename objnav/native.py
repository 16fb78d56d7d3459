"""Load-order guard for native libraries that cannot share a process in just any order.

Mesa's llvmpipe (behind pybullet's EGL renderer) and triton (imported by torch's
compiler stack, e.g. through torchvision) each bring their own LLVM. If the EGL plugin
loads first, importing triton later crashes the process with a segmentation fault;
the other order works. Call :func:`preload_before_egl` before loading the EGL plugin in
any process that may also import torch.
"""

from __future__ import annotations

import importlib
import importlib.util


def preload_before_egl() -> bool:
    """Import triton now if it is installed; return whether it was."""
    if importlib.util.find_spec("triton") is None:
        return False
    importlib.import_module("triton")
    return True
