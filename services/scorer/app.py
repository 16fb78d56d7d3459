"""HTTP edge of the scorer service: validate, call the core, store, respond."""

from __future__ import annotations

from fastapi import FastAPI

from objnav.service.app import create_service_app
from services.scorer.settings import ScorerSettings


def create_app(settings: ScorerSettings) -> FastAPI:
    return create_service_app(
        settings,
        title="objnav scorer",
        description="The scorer service of objnav.",
    )
