"""Reading a Habitat ObjectNav episodes file (``.json.gz`` or ``.json``): its bytes and its
unconverted episodes. No house data here: converting an episode into the scene frame is the
simulator's (``services.sim.gibson.episodes.episode_from_habitat``)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

from objnav.contracts.gibson import GibsonError
from objnav.errors import ObjnavError


def _invalid(where: str, message: str, **details: Any) -> ObjnavError:
    return ObjnavError(GibsonError.GIBSON_EPISODE_INVALID, f"{where}: {message}", **details)


def parse_habitat_json(raw: bytes, name: str) -> list[Any]:
    """The unconverted episodes of a Habitat ObjectNav file's bytes (gzip or plain JSON)."""
    try:
        text = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        data = json.loads(text)
    except (EOFError, gzip.BadGzipFile, UnicodeDecodeError, ValueError, OSError) as exc:
        raise _invalid(name, f"not readable (gzip) JSON: {exc}") from None
    episodes = data.get("episodes") if isinstance(data, dict) else None
    if not isinstance(episodes, list):
        raise _invalid(name, 'expected {"episodes": [...]}')
    return episodes


def read_habitat_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise _invalid(path.name, f"not readable: {exc.strerror or exc}", file=str(path)) from None
