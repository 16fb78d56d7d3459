"""Named dependencies for route handlers (``SettingsDep``, ``StoreDep``) and body readers."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
import numpy.typing as npt
from fastapi import Depends, Request

from objnav.encoding import ARRAY_MEDIA_TYPE, ArraySpec, decode_array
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


async def read_array_body(
    request: Request, spec: ArraySpec | None = None, name: str = "body"
) -> npt.NDArray[np.generic]:
    """Decode a binary array body (:data:`~objnav.encoding.ARRAY_MEDIA_TYPE`)."""
    got = media_type_of(request)
    if got != ARRAY_MEDIA_TYPE:
        raise ObjnavError(
            CommonError.UNSUPPORTED_MEDIA_TYPE,
            f"Content-Type must be {ARRAY_MEDIA_TYPE}, got {got or 'none'}",
        )
    return decode_array(await request.body(), spec, name=name)
