"""HTTP edge of the detector service: validate, call the core, store, respond."""

from __future__ import annotations

from fastapi import FastAPI

from objnav.service.app import create_service_app
from services.detector.settings import DetectorSettings


def create_app(settings: DetectorSettings) -> FastAPI:
    return create_service_app(
        settings,
        title="objnav detector",
        description="The detector service of objnav.",
    )
