"""Named dependencies for route handlers (``SettingsDep``, ``StoreDep``) and body readers."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
import numpy.typing as npt
from fastapi import Depends, Path, Request

from objnav.contracts.common import ID_REGEX, MAX_ID_CHARS
from objnav.encoding import ARRAY_MEDIA_TYPE, ArrayHeader, ArraySpec, check_encoded, decode_array
from objnav.errors import CommonError, ObjnavError
from objnav.settings import ServiceSettings
from objnav.store import Store


def get_settings(request: Request) -> ServiceSettings:
    settings: ServiceSettings = request.app.state.settings
    return settings


def get_store(request: Request) -> Store:
    store: Store = request.app.state.store
    return store


SettingsDep = Annotated[ServiceSettings, Depends(get_settings)]
EpisodeIdPath = Annotated[
    str, Path(pattern=ID_REGEX, max_length=MAX_ID_CHARS, description="Episode id (1-128 of A-Za-z0-9._:-).")
]
"""An ``{episode_id}`` path parameter: checked (422) and documented in the OpenAPI document."""
RunIdPath = Annotated[str, Path(pattern=ID_REGEX, max_length=MAX_ID_CHARS, description="Run id.")]
FrameIdPath = Annotated[str, Path(pattern=ID_REGEX, max_length=MAX_ID_CHARS, description="Frame id.")]
StoreDep = Annotated[Store, Depends(get_store)]


def media_type_of(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


def require_media_type(*accepted: str) -> Any:
    """Dependency: the request body must be one of ``accepted`` media types (else 415)."""

    def check(request: Request) -> None:
        got = media_type_of(request)
        if got not in accepted:
            raise ObjnavError(
                CommonError.UNSUPPORTED_MEDIA_TYPE,
                f"Content-Type must be {' or '.join(accepted)}, got {got or 'none'}",
                accepted=list(accepted),
            )

    return Depends(check)


JsonBody = require_media_type("application/json")


async def read_encoded_array_body(
    request: Request, spec: ArraySpec | None = None, name: str = "body"
) -> tuple[bytes, ArrayHeader]:
    """A binary array body checked as :func:`read_array_body` checks it, but kept encoded (for
    receivers that store it as it came: one copy of the body, never the decoded size)."""
    _require_array_media_type(request)
    settings: ServiceSettings = request.app.state.settings
    body = await request.body()
    return body, check_encoded(body, spec, name=name, max_nbytes=settings.max_array_bytes)


def _require_array_media_type(request: Request) -> None:
    got = media_type_of(request)
    if got != ARRAY_MEDIA_TYPE:
        raise ObjnavError(
            CommonError.UNSUPPORTED_MEDIA_TYPE,
            f"Content-Type must be {ARRAY_MEDIA_TYPE}, got {got or 'none'}",
        )


async def read_array_body(
    request: Request, spec: ArraySpec | None = None, name: str = "body"
) -> npt.NDArray[np.generic]:
    """Decode a binary array body (:data:`~objnav.encoding.ARRAY_MEDIA_TYPE`): its header is
    checked against ``spec`` and the service's ``max_array_bytes`` before anything is decompressed."""
    _require_array_media_type(request)
    settings: ServiceSettings = request.app.state.settings
    return decode_array(await request.body(), spec, name=name, max_nbytes=settings.max_array_bytes)
