"""Contract fuzzing of all six services (schemathesis over each app's own OpenAPI document), in
process with the lifespan running and a real Redis: schema-valid and schema-invalid requests to
every operation, checked for no server error, a documented status code, a documented content
type and a body that matches the documented schema.

Bounded: ``OBJNAV_FUZZ_EXAMPLES`` examples per operation and mode (default 10: about 4 min on 2
loaded cores). Checks the ones the issue targets; ``positive_data_acceptance`` is not among them
(a schema-valid pose far outside the map is rightly a typed 422, which that check counts as a
failure).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager, suppress
from typing import Any

import pytest
import schemathesis
from fastapi import FastAPI
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from objnav.testing import RedisServer

pytestmark = pytest.mark.fuzz
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]
EXAMPLES = int(os.environ.get("OBJNAV_FUZZ_EXAMPLES", "10"))
STREAMING_PATHS = frozenset({"/viewer/episodes/{episode_id}/events"})
"""Server-sent events wait for an episode that has not started yet (up to an hour): not a request and
response to fuzz. Its typed errors are tested with the viewer (tests/service/orchestrator/test_viewer.py)."""
FAST_SCENES = ("procgen:1", "procgen:2")
"""Schema-valid procgen seeds are mapped onto these: a new house per example would take minutes."""


def _apps(redis_url: str, tmp: str) -> dict[str, Callable[[], FastAPI]]:
    from pathlib import Path

    from services.detector.app import create_app as detector
    from services.detector.settings import BackendKind, DetectorSettings
    from services.mapper.app import create_app as mapper
    from services.mapper.settings import MapperSettings
    from services.orchestrator.app import create_app as orchestrator
    from services.orchestrator.settings import OrchestratorSettings
    from services.planner.app import create_app as planner
    from services.planner.settings import PlannerSettings
    from services.scorer.app import create_app as scorer
    from services.scorer.settings import ScorerSettings
    from services.sim.app import create_app as sim
    from services.sim.settings import SimSettings
    from tests.unit.scorer.tiny_lm import build_tiny_gpt2

    return {
        "sim": lambda: sim(SimSettings(redis_url=redis_url)),
        "mapper": lambda: mapper(MapperSettings(redis_url=redis_url)),
        "detector": lambda: detector(DetectorSettings(redis_url=redis_url, backend=BackendKind.GROUND_TRUTH)),
        "scorer": lambda: scorer(
            ScorerSettings(
                redis_url=redis_url,
                model=str(build_tiny_gpt2(Path(tmp) / "tiny-gpt2")),
                model_cache_dir=Path(tmp) / "models",
                embedding_model="",
                dtype="float32",
                load_in_background=False,
                detector_url="http://127.0.0.1:9",
            )
        ),
        "planner": lambda: planner(PlannerSettings(redis_url=redis_url)),
        "orchestrator": lambda: orchestrator(
            OrchestratorSettings(redis_url=redis_url, sim_url="http://127.0.0.1:9", workers=1)
        ),
    }


def _in_process_sim(sim_http: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    """The orchestrator app's simulator (what queueing a run asks) as the sim app in process."""
    from objnav.clients.sim import SimClient
    from services.orchestrator import app as orchestrator_app

    @contextmanager
    def sim_only(_: Any, in_process: bool) -> Iterator[SimClient]:
        yield SimClient(sim_http)

    monkeypatch.setattr(orchestrator_app, "sim_only", sim_only)


@pytest.fixture(scope="module")
def redis_for_fuzz() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


def _speed_up(case: Any) -> None:
    body = case.body if isinstance(case.body, dict) else None
    if body is not None and isinstance(body.get("scene"), str) and body["scene"].startswith("procgen:"):
        body["scene"] = FAST_SCENES[len(body["scene"]) % len(FAST_SCENES)]
    if body is not None and "max_steps" in body:
        body["max_steps"] = 1
    path = case.path_parameters or {}
    if isinstance(path.get("scene"), str) and path["scene"].startswith("procgen:"):
        path["scene"] = FAST_SCENES[0]


def _transport(case: Any) -> dict[str, Any]:
    """The case's request for the test client; multipart parts the generator made of numbers
    become their text (the test client cannot send an int as a part; a real client sends text)."""
    kwargs: dict[str, Any] = case.as_transport_kwargs(base_url="http://testserver")
    if kwargs.get("files"):
        kwargs["files"] = [
            (name, (part[0], part[1] if isinstance(part[1], bytes | str) else str(part[1]), *part[2:]))
            for name, part in kwargs["files"]
        ]
    return kwargs


def _fuzz(client: TestClient, operation: Any, mode: GenerationMode, failures: list[str]) -> None:
    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        derandomize=True,
        database=None,
        phases=[Phase.explicit, Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    def probe(case: Any) -> None:
        _speed_up(case)
        response = client.request(**_transport(case))
        try:
            case.validate_response(response, checks=CHECKS)
        except Exception as exc:  # collect, so one run reports every operation's failures
            failures.append(f"{operation.label} [{mode.value}]: {str(exc)[:700]}")

    with suppress(Unsatisfiable):  # nothing to make invalid (an operation without parameters or body)
        probe()


@pytest.mark.parametrize("service", ["sim", "mapper", "detector", "scorer", "planner", "orchestrator"])
def test_fuzz_every_operation(
    service: str, redis_for_fuzz: RedisServer, tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    apps = _apps(redis_for_fuzz.url, str(tmp_path))
    make = apps[service]
    failures: list[str] = []
    with ExitStack() as stack:
        if service == "orchestrator":  # it asks the simulator to convert Habitat episodes
            _in_process_sim(stack.enter_context(TestClient(apps["sim"]())), monkeypatch)
        client = stack.enter_context(TestClient(make(), raise_server_exceptions=False))
        schema = schemathesis.openapi.from_dict(client.get("/openapi.json").json())
        for result in schema.get_all_operations():
            operation = result.ok()
            if operation.path in STREAMING_PATHS:
                continue
            for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
                _fuzz(client, operation, mode, failures)
    assert not failures, f"{len(failures)} failures:\n\n" + "\n\n".join(sorted(set(failures))[:20])


@pytest.mark.parametrize("service", ["sim", "mapper", "detector", "scorer", "planner", "orchestrator"])
def test_an_unparseable_json_body_is_the_same_typed_422_on_every_service(
    service: str, redis_for_fuzz: RedisServer, tmp_path: Any
) -> None:
    with TestClient(_apps(redis_for_fuzz.url, str(tmp_path))[service]()) as client:
        paths = client.get("/openapi.json").json()["paths"]
        json_posts = [
            path
            for path, operations in paths.items()
            if "application/json" in operations.get("post", {}).get("requestBody", {}).get("content", {})
        ]
        assert json_posts
        for path in json_posts:
            url = path.replace("{episode_id}", "ep-1")
            answer = client.post(url, content=b'{"not json', headers={"content-type": "application/json"})
            assert answer.status_code == 422, (path, answer.text)
            assert answer.json()["error"]["code"] == "VALIDATION_ERROR"
