"""HTTP edge of the planner service: validate, call the core, store, respond."""

from __future__ import annotations

from fastapi import FastAPI

from objnav.service.app import create_service_app
from services.planner.settings import PlannerSettings


def create_app(settings: PlannerSettings) -> FastAPI:
    return create_service_app(
        settings,
        title="objnav planner",
        description="The planner service of objnav.",
    )
