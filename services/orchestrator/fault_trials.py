"""Fault trials: an episode through the real services while one of them (or Redis) is killed
mid-episode and ``objnav up`` restarts it; and a run posted to the orchestrator service while the
orchestrator itself is killed. Used by tests/integration/test_faults.py (one trial per target)
and benchmarks/bench_faults.py (the 10-trials-per-target tally)."""

from __future__ import annotations

import json
import signal
import threading
import time
import uuid
from dataclasses import dataclass
from typing import Any

import httpx

from objnav.contracts.orchestrator import DetectorKind, EpisodeResult, EpisodeSpec, Policy
from objnav.store import Store, connect
from objnav.testing import UpStack, wait_until
from services.orchestrator.outputs import LIVE_PART, run_episode
from services.orchestrator.queue import RunQueue
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import http_ports

REDIS = "redis"
FAULT_TARGETS = ("sim", "mapper", "detector", "scorer", "planner", REDIS)


@dataclass
class Trial:
    target: str
    result: EpisodeResult
    killed_at_step: int | None
    restart_error: str | None

    @property
    def finished(self) -> bool:
        """The episode ended as a navigation outcome (success or not), not as a system failure."""
        killed = self.killed_at_step is not None and not self.restart_error
        return killed and self.result.failure_reason is None


def orchestrator_settings(stack: UpStack, retry_window_s: float = 90.0) -> OrchestratorSettings:
    return OrchestratorSettings(
        redis_url=stack.redis_url,
        sim_url=stack.url("sim"),
        mapper_url=stack.url("mapper"),
        detector_url=stack.url("detector"),
        scorer_url=stack.url("scorer"),
        planner_url=stack.url("planner"),
        retry_window_s=retry_window_s,
    )


def run_trial(
    stack: UpStack, target: str, spec: EpisodeSpec, kill_at_step: int = 3, retry_window_s: float = 90.0
) -> Trial:
    """Run ``spec``; at ``kill_at_step`` kill ``target`` (SIGKILL; Redis: SIGTERM, a restart that
    keeps its append-only file) and run ``objnav up`` in the background while the episode goes on."""
    killed: dict[str, Any] = {"step": None, "error": None}
    restarter: list[threading.Thread] = []

    def restart() -> None:
        try:
            stack.up()
        except Exception as exc:  # reported by the trial, not raised in the episode's thread
            killed["error"] = f"{type(exc).__name__}: {exc}"

    def hook(state: Any, _: Any) -> None:
        if killed["step"] is None and state.step.step >= kill_at_step:
            stack.kill(target, signal.SIGTERM if target == REDIS else signal.SIGKILL)
            killed["step"] = state.step.step
            thread = threading.Thread(target=restart, name=f"objnav-up-{target}")
            thread.start()
            restarter.append(thread)

    with http_ports(orchestrator_settings(stack, retry_window_s), spec.detector) as wired:
        result = run_episode(wired, spec, animate=False, extra_hook=hook)
    for thread in restarter:
        thread.join(timeout=900)
    return Trial(target, result, killed["step"], killed["error"])


def trial_spec(index: int = 0, max_steps: int = 20) -> EpisodeSpec:
    return EpisodeSpec(
        scene="procgen:100000",
        goal="bed",
        episode_index=index,
        policy=Policy.LLM_FRONTIER,
        detector=DetectorKind.YOLO,
        max_steps=max_steps,
    )


ORCHESTRATOR = "orchestrator"


@dataclass
class RunTrial:
    """A run posted to the orchestrator service, the service killed while the run's second
    episode was under way, and ``objnav up`` run again."""

    run_id: str
    total: int
    before_kill: dict[str, dict[str, Any]]
    results: dict[str, dict[str, Any]]
    killed_at_step: int | None
    restart_s: float
    restart_error: str | None
    served_total: int | None

    @property
    def finished(self) -> bool:
        """Every episode recorded once, as a navigation outcome; what finished before the kill
        kept as it was; the orchestrator's own view of the run agrees."""
        kept = all(self.results.get(key) == result for key, result in self.before_kill.items())
        outcomes = all(r.get("failure_reason") is None for r in self.results.values())
        return (
            self.killed_at_step is not None
            and self.restart_error is None
            and bool(self.before_kill)
            and len(self.results) == self.total == self.served_total
            and kept
            and outcomes
        )

    def reason(self) -> str:
        if self.restart_error:
            return self.restart_error
        failures = [str(r["failure_reason"]) for r in self.results.values() if r.get("failure_reason")]
        return "; ".join(failures) or f"{len(self.results)} of {self.total} results"


def _running_step(store: Any, episode_keys: set[str], since_s: float) -> int | None:
    """The step of a live (not done) episode of ``episode_keys`` updated after ``since_s``."""
    for key in store.redis.scan_iter(match=f"objnav:episode:*:{LIVE_PART}", count=1000):
        live = json.loads(store.redis.get(key) or "{}")
        fresh = (live.get("updated_at_s") or 0) >= since_s and not live.get("done")
        if fresh and EpisodeSpec.model_validate(live["spec"]).episode_key in episode_keys:
            return int(live["step"])
    return None


def run_orchestrator_trial(
    stack: UpStack, index: int = 0, max_steps: int = 12, kill_at_step: int = 3, timeout_s: float = 900.0
) -> RunTrial:
    """Post a run of two episodes to the orchestrator service; once the first is recorded and
    the second has reached ``kill_at_step``, ``kill -9`` the orchestrator and run ``objnav up``;
    wait for the run to end by itself (the restarted service resumes it)."""
    store = Store(connect(stack.redis_url), 3600)
    run_id = f"fault-orchestrator-{index}-{uuid.uuid4().hex[:8]}"
    request = {
        "scenes": "procgen:100000",
        "goals": "bed",
        "episodes_per_goal": 2,
        "max_steps": max_steps,
        "detector": DetectorKind.YOLO.value,
        "run_id": run_id,
    }
    queue = RunQueue(store, run_id)
    with httpx.Client(base_url=stack.url(ORCHESTRATOR), timeout=120) as http:
        posted_at = time.time()
        answer = http.post("/v1/runs", json=request)
        answer.raise_for_status()
        total = int(answer.json()["total"])
        killed_at: list[int] = []

        def second_under_way() -> bool:
            done = queue.finished_keys()
            if not done:
                return False
            rows: Any = store.redis.xrange(queue.jobs_key)  # redis-py types replies loosely: bytes here
            specs = {str(json.loads(f[b"job"])["episode_key"]) for _, f in rows}
            step = _running_step(store, specs - done, posted_at)
            if step is not None and step >= kill_at_step:
                killed_at.append(step)
                return True
            return False

        wait_until(second_under_way, timeout_s, "the run's second episode under way", poll_s=0.2)
        before = {str(r["episode_key"]): r for r in queue.results()}
        stack.kill(ORCHESTRATOR, signal.SIGKILL)
        start = time.perf_counter()
        error = None
        try:
            stack.up()
        except Exception as exc:
            error = f"{type(exc).__name__}: {exc}"
        restart_s = time.perf_counter() - start
        served: int | None = None
        if error is None:
            wait_until(lambda: len(queue.finished_keys()) >= total, timeout_s, "the run resumed", 0.5)
            served = int(http.get(f"/v1/runs/{run_id}").json()["finished"])
    results = {str(r["episode_key"]): r for r in queue.results()}
    step = killed_at[0] if killed_at else None
    return RunTrial(run_id, total, before, results, step, restart_s, error, served)
