"""Where each service's settings class and app factory live (imported lazily by name).

Lazy imports keep ``objnav status`` and the orchestrator free of torch and pybullet.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fastapi import FastAPI

from objnav.settings import DEFAULT_PORTS, ServiceName, ServiceSettings


@dataclass(frozen=True)
class ServiceSpec:
    name: ServiceName
    settings_path: str
    app_path: str

    @property
    def default_port(self) -> int:
        return DEFAULT_PORTS[self.name]

    def settings_class(self) -> type[ServiceSettings]:
        cls: type[ServiceSettings] = _load(self.settings_path)
        return cls

    def app_factory(self) -> Callable[[Any], FastAPI]:
        factory: Callable[[Any], FastAPI] = _load(self.app_path)
        return factory


def _load(path: str) -> Any:
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


def _spec(name: ServiceName, cls: str) -> ServiceSpec:
    return ServiceSpec(name, f"services.{name}.settings:{cls}", f"services.{name}.app:create_app")


SERVICES: dict[ServiceName, ServiceSpec] = {
    spec.name: spec
    for spec in (
        _spec(ServiceName.SIM, "SimSettings"),
        _spec(ServiceName.MAPPER, "MapperSettings"),
        _spec(ServiceName.DETECTOR, "DetectorSettings"),
        _spec(ServiceName.SCORER, "ScorerSettings"),
        _spec(ServiceName.PLANNER, "PlannerSettings"),
        _spec(ServiceName.ORCHESTRATOR, "OrchestratorSettings"),
    )
}
# `objnav up` starts the orchestrator last: it talks to all the others.
START_ORDER: tuple[ServiceName, ...] = (
    ServiceName.SIM,
    ServiceName.MAPPER,
    ServiceName.DETECTOR,
    ServiceName.SCORER,
    ServiceName.PLANNER,
    ServiceName.ORCHESTRATOR,
)


def spec_of(name: str) -> ServiceSpec:
    try:
        return SERVICES[ServiceName(name)]
    except ValueError:
        known = ", ".join(s.value for s in ServiceName)
        raise SystemExit(f"unknown service {name!r}; known: {known}") from None
