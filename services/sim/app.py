"""HTTP edge of the sim service: validate, call the core, store, respond."""

from __future__ import annotations

from fastapi import FastAPI

from objnav.service.app import create_service_app
from services.sim.settings import SimSettings


def create_app(settings: SimSettings) -> FastAPI:
    return create_service_app(
        settings,
        title="objnav sim",
        description="The sim service of objnav.",
    )
