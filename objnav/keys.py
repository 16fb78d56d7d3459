"""The Redis key schema, in one place.

=====================================  ==========  =======================================
key                                    type        written by / holds
=====================================  ==========  =======================================
``objnav:frame:{frame_id}``            hash        frame source (sim, robot): one field per
                                                   channel (``rgb``, ``depth``, ``semantic``,
                                                   encoded arrays) and ``meta`` (JSON)
``objnav:episode:{episode_id}:{part}``  any         per-episode state of one service, e.g.
                                                   ``sim``, ``map``, ``observations``,
                                                   ``objects``, ``planner``
``objnav:cache:{kind}:{digest}``       string      caches (detections, scores) by content key
``objnav:run:{run_id}:{part}``         any         evaluation runs: never expire
``objnav:runs:active``                 set         runs that may still have queued episodes
=====================================  ==========  =======================================

Frame and episode keys carry a time-to-live (settings ``episode_ttl_s``); run
records do not. Ids are validated by :func:`check_id` before they become keys.
"""

from __future__ import annotations

import hashlib
import re

from objnav.errors import CommonError, ObjnavError

PREFIX = "objnav"
ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._:-]{0,127}$")
"""Episode, frame and run ids: 1-128 chars of letters, digits and ``._:-``."""


def check_id(value: str, what: str = "id") -> str:
    if not ID_PATTERN.fullmatch(value):
        raise ObjnavError(
            CommonError.VALIDATION_ERROR,
            f"invalid {what} {value!r}: use 1-128 letters, digits or . _ : -",
            field=what,
        )
    return value


def frame(frame_id: str) -> str:
    return f"{PREFIX}:frame:{check_id(frame_id, 'frame id')}"


def frame_id_of(frame_key: str) -> str:
    """Inverse of :func:`frame`: accept either a frame id or a full frame key."""
    head = f"{PREFIX}:frame:"
    return check_id(frame_key[len(head) :] if frame_key.startswith(head) else frame_key, "frame id")


def episode(episode_id: str, part: str) -> str:
    return f"{PREFIX}:episode:{check_id(episode_id, 'episode id')}:{part}"


def cache(kind: str, *parts: str) -> str:
    digest = hashlib.sha256("\x1f".join(parts).encode()).hexdigest()[:32]
    return f"{PREFIX}:cache:{kind}:{digest}"


ACTIVE_RUNS = f"{PREFIX}:runs:active"
"""Set of run ids that may still have queued episodes (what a worker without a run id serves)."""


def run(run_id: str, part: str) -> str:
    return f"{PREFIX}:run:{check_id(run_id, 'run id')}:{part}"
