"""Typed failures raised by the mapper cores (codes live in objnav.contracts.mapper)."""

from __future__ import annotations

from typing import Any

from objnav.contracts.mapper import MapperError
from objnav.errors import ObjnavError


def bad_depth(message: str, **details: Any) -> ObjnavError:
    return ObjnavError(MapperError.BAD_DEPTH, message, **details)


def pose_jump(message: str, **details: Any) -> ObjnavError:
    return ObjnavError(MapperError.POSE_JUMP, message, **details)


def off_map(message: str, **details: Any) -> ObjnavError:
    return ObjnavError(MapperError.POSE_OFF_MAP, message, **details)
