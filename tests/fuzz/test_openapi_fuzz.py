"""Contract fuzzing of all six services (schemathesis over each app's own OpenAPI document), in
process with the lifespan running and a real Redis (the orchestrator's run requests also reach a
real sim process): schema-valid and schema-invalid requests to every operation, checked with
every check schemathesis has (its CLI's ``--checks all``): no server error, documented status
codes, content types, headers and bodies, schema-invalid data rejected, schema-valid data accepted.

Schema-valid data may still get the typed 4xx of ``NOT_IN_THE_DOCUMENT``: rules no OpenAPI
document can state (binary formats, what is stored or loaded, cross-field rules), each with its
reason; any other refusal of schema-valid data fails the test.

Bounded: ``OBJNAV_FUZZ_EXAMPLES`` examples per operation and mode (default 10, about 1,000
requests); ``benchmarks/bench_fuzz.py`` runs the large version and prints the tally.
"""

from __future__ import annotations

import json
import os
import re
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import ExitStack, suppress
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi import FastAPI
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import CHECKS as REGISTERED_CHECKS
from schemathesis.checks import load_all_checks
from schemathesis.core.failures import FailureGroup
from schemathesis.openapi.checks import RejectedPositiveData

from objnav.testing import RedisServer, ServiceProcess, free_port

pytestmark = pytest.mark.fuzz
load_all_checks()
CHECKS = REGISTERED_CHECKS.get_all()
"""Every check schemathesis has (its CLI's ``--checks all``)."""
BINARY = "a binary body (objnav array, PNG/JPEG image): OpenAPI names the media type, not its format"
STATE = "depends on what is stored or loaded, not on the request alone"
RULE = "a rule JSON Schema cannot state"
ANY = "*"
NOT_IN_THE_DOCUMENT: dict[tuple[str, str], str] = {
    # positive_data_acceptance only: a schema-valid request may still get these typed 4xx (route,
    # error code), for the reasons given; every other check, and this one for any other answer,
    # must pass
    (ANY, "MALFORMED_ARRAY"): BINARY,
    (ANY, "ARRAY_SPEC_MISMATCH"): BINARY,
    (ANY, "INVALID_MAP"): BINARY,
    (ANY, "NOT_AN_IMAGE"): BINARY,
    ("/v1/agents/{agent_id}/steps", "BAD_STEP_BODY"): BINARY,
    ("/v1/agents/{agent_id}/steps", "UNSUPPORTED_MEDIA_TYPE"): f"{BINARY}; the generator sends no body",
    ("/v1/frames/{frame_id}/{channel}", "UNSUPPORTED_MEDIA_TYPE"): f"{BINARY}; the generator sends no body",
    ("/v1/score/frames", "VALIDATION_ERROR"): "a part is an image or a frame key by whether it has a "
    "file name (Content-Disposition), which a schema cannot say",
    ("/v1/episodes", "UNKNOWN_GOAL"): f"{STATE}: the scene's own object categories (sim)",
    (ANY, "POSE_OUTSIDE_MAP"): f"{STATE}: the stored map's extent",
    (ANY, "GOAL_OUTSIDE_MAP"): f"{STATE}: the stored map's extent",
    (ANY, "START_NOT_NAVIGABLE"): f"{STATE}: the scene's floor",
    (ANY, "GIBSON_EPISODE_INVALID"): f"{STATE}: Habitat episodes checked against this machine's Gibson data",
    (ANY, "UNKNOWN_MODEL"): f"{STATE}: the loaded language model's name",
    (ANY, "GROUND_TRUTH_UNAVAILABLE"): f"{STATE}: the configured detector backend reads masks, not images",
    (ANY, "GOAL_NOT_IN_LABELS"): f"{RULE}: one field's value must be among another's",
    (ANY, "DUPLICATE_ID"): f"{RULE}: distinct by one member of each item (uniqueItems compares whole items)",
    (ANY, "BAD_WORD"): f"{RULE}: Unicode printability (Python's re has no \\p classes)",
    ("/v1/runs", "RUN_TOO_LARGE"): f"{RULE}: a product of list lengths (scenes x goals x ...)",
    ("/v1/runs", "BAD_RANGE"): f"{RULE}: 'procgen:A-B' needs A <= B",
}
"""Typed 4xx answers to schema-valid requests that the documents cannot rule out."""


def _excused(path: str, code: str | None) -> bool:
    return code is not None and ((path, code) in NOT_IN_THE_DOCUMENT or (ANY, code) in NOT_IN_THE_DOCUMENT)


EXAMPLES = int(os.environ.get("OBJNAV_FUZZ_EXAMPLES", "10"))
TALLY_DIR = os.environ.get("OBJNAV_FUZZ_TALLY_DIR")
"""If set, each service's tally (requests, statuses, failures, excused answers) is written there."""
STREAMING_PATHS = frozenset({"/viewer/episodes/{episode_id}/events"})
"""Server-sent events wait for an episode that has not started yet (up to an hour): not a request and
response to fuzz. Its typed errors are tested with the viewer (tests/service/orchestrator/test_viewer.py)."""
FAST_SCENES = ("procgen:1", "procgen:2")
"""Schema-valid procgen seeds are mapped onto these: a new house per example would take minutes."""


def _apps(
    redis_url: str, tmp: str, sim_url: str = "http://127.0.0.1:9", detector_http: Any = None
) -> dict[str, Callable[[], FastAPI]]:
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
            ),
            detector_http=detector_http,
        ),
        "planner": lambda: planner(PlannerSettings(redis_url=redis_url)),
        "orchestrator": lambda: orchestrator(
            OrchestratorSettings(redis_url=redis_url, sim_url=sim_url, workers=1, retry_window_s=0)
        ),
    }


@pytest.fixture(scope="module")
def redis_for_fuzz() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def sim_for_fuzz(redis_for_fuzz: RedisServer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real sim process: the orchestrator asks it about a run's scenes before queueing."""
    port = free_port()
    env = {"OBJNAV_SIM_REDIS_URL": redis_for_fuzz.url}
    sim = ServiceProcess("sim", env, port, tmp_path_factory.mktemp("fuzz-sim"))
    try:
        sim.wait_responding(180.0)
        yield sim.url
    finally:
        sim.stop()


def _speed_up(case: Any) -> None:
    body = case.body if isinstance(case.body, dict) else None
    if body is not None and isinstance(body.get("scenes"), str):
        ranged = re.sub(r"procgen:\d+-\d+", "procgen:1-2", body["scenes"])  # a range of two houses
        body["scenes"] = re.sub(r"procgen:\d+(?!-)", FAST_SCENES[0], ranged)
    if body is not None and isinstance(body.get("scene"), str) and body["scene"].startswith("procgen:"):
        body["scene"] = FAST_SCENES[len(body["scene"]) % len(FAST_SCENES)]
    if body is not None and "max_steps" in body:
        body["max_steps"] = 1
    if body is not None and "episodes_per_goal" in body:
        body["episodes_per_goal"] = 1  # the service's worker runs every episode queued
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


def _code(response: Any) -> str | None:
    try:
        return str(response.json()["error"]["code"])
    except (ValueError, KeyError, TypeError):
        return None


def _fuzz(
    client: TestClient, operation: Any, mode: GenerationMode, failures: list[str], tally: Counter[str]
) -> None:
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
        tally["requests"] += 1
        tally[f"status {response.status_code}"] += 1
        try:
            case.validate_response(response, checks=CHECKS)
        except FailureGroup as group:  # collect, so one run reports every operation's failures
            for failure in group.exceptions:
                if isinstance(failure, RejectedPositiveData) and _excused(operation.path, _code(response)):
                    tally[f"excused {_code(response)}"] += 1
                    continue
                tally[f"failed {failure.title}"] += 1
                answer = f"{response.status_code} {response.text[:240]}"
                failures.append(f"{operation.label} [{mode.value}] {failure.title}: {answer}")
        except Exception as exc:
            tally[f"failed {type(exc).__name__}"] += 1
            failures.append(f"{operation.label} [{mode.value}]: {str(exc)[:700]}")

    with suppress(Unsatisfiable):  # nothing to make invalid (an operation without parameters or body)
        probe()


@pytest.mark.parametrize("service", ["sim", "mapper", "detector", "scorer", "planner", "orchestrator"])
def test_fuzz_every_operation(
    service: str, redis_for_fuzz: RedisServer, tmp_path: Any, request: pytest.FixtureRequest
) -> None:
    sim_url = request.getfixturevalue("sim_for_fuzz") if service == "orchestrator" else "http://127.0.0.1:9"
    peers = ExitStack()
    detector_http = None
    if service == "scorer":  # valid frame keys reach the detector: an in-process one answers
        detector_app = _apps(redis_for_fuzz.url, str(tmp_path))["detector"]()
        detector_http = peers.enter_context(TestClient(detector_app))
    make = _apps(redis_for_fuzz.url, str(tmp_path), sim_url, detector_http)[service]
    failures: list[str] = []
    tally: Counter[str] = Counter()
    with TestClient(make(), raise_server_exceptions=False) as client:
        if service == "orchestrator":  # the contract of POST /v1/runs, not the running of its episodes
            client.app.state.start_workers = lambda run_id: None  # type: ignore[attr-defined]
        schema = schemathesis.openapi.from_dict(client.get("/openapi.json").json())
        for result in schema.get_all_operations():
            operation = result.ok()
            if operation.path in STREAMING_PATHS:
                continue
            for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
                _fuzz(client, operation, mode, failures, tally)
    peers.close()
    if TALLY_DIR:  # benchmarks/bench_fuzz.py reads these
        Path(TALLY_DIR, f"{service}.json").write_text(json.dumps(dict(tally), indent=1))
    assert not failures, f"{len(failures)} failures:\n\n" + "\n\n".join(sorted(set(failures))[:40])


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
