"""HTTP edge of the mapper service: validate, call the core, store, respond."""

from __future__ import annotations

from fastapi import FastAPI

from objnav.service.app import create_service_app
from services.mapper.settings import MapperSettings


def create_app(settings: MapperSettings) -> FastAPI:
    return create_service_app(
        settings,
        title="objnav mapper",
        description="The mapper service of objnav.",
    )
