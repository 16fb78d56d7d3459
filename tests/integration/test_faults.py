"""Faults mid-episode on the system `objnav up` starts: kill -9 of each service (its process
group) followed by `objnav up`, and a Redis restart; each episode must finish as a navigation
outcome, never as a system failure. One trial per target here (bounded); benchmarks/bench_faults.py
runs ten per target and prints the tally."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from objnav.testing import UpStack
from services.orchestrator.fault_trials import FAULT_TARGETS, run_orchestrator_trial, run_trial, trial_spec

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[UpStack]:
    up = UpStack(tmp_path_factory.mktemp("fault-stack"))
    try:
        up.up()
        yield up
    finally:
        up.down()


@pytest.mark.parametrize("target", FAULT_TARGETS)
def test_an_episode_survives_a_killed_service_and_objnav_up(stack: UpStack, target: str) -> None:
    trial = run_trial(
        stack, target, trial_spec(index=FAULT_TARGETS.index(target), max_steps=12), kill_at_step=3
    )
    assert trial.killed_at_step == 3 and trial.restart_error is None
    assert trial.result.failure_reason is None, trial.result.failure_reason
    assert trial.result.steps > 3
    for name in ("sim", "mapper", "detector", "scorer", "planner"):  # everything is back
        assert httpx.get(f"{stack.url(name)}/readyz", timeout=10).status_code == 200


@pytest.mark.timeout(1200)  # two episodes and a restart on a loaded machine
def test_a_run_survives_a_killed_orchestrator_and_objnav_up(stack: UpStack) -> None:
    """What a user expects of `POST /v1/runs` when the orchestrator dies (kill -9) and `objnav
    up` restarts it: the run goes on by itself; what finished before is kept as it was; the
    episode under way is redone (its worker is known dead at once); every episode is recorded
    once, as a navigation outcome."""
    trial = run_orchestrator_trial(stack, max_steps=12, kill_at_step=3)
    assert trial.killed_at_step is not None and trial.killed_at_step >= 3
    assert trial.restart_error is None
    assert len(trial.before_kill) == 1 and trial.total == 2
    assert trial.finished, trial.reason()
