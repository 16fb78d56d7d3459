"""HTTP edge of the orchestrator: runs, live episodes, and frame upload for robots."""

from __future__ import annotations

from fastapi import FastAPI

from objnav.service.app import create_service_app
from objnav.service.frames import router as frames_router
from services.orchestrator.settings import OrchestratorSettings


def create_app(settings: OrchestratorSettings) -> FastAPI:
    return create_service_app(
        settings,
        title="objnav orchestrator",
        description="Runs episodes through the services; accepts frames from robots and recordings.",
        routers=[frames_router],
    )
