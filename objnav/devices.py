"""Which torch device a service's models run on."""

from __future__ import annotations


def resolve_device(device: str) -> str:
    """``auto`` -> ``cuda:0`` when a GPU is usable, else ``cpu``; anything else passes through.

    torch is imported only here, when a service with models asks.
    """
    if device != "auto":
        return device
    import torch

    return "cuda:0" if torch.cuda.is_available() else "cpu"
