"""Fault trials: an episode through the real services while one of them (or Redis) is killed
mid-episode and ``objnav up`` restarts it. Used by tests/integration/test_faults.py (one trial
per service) and benchmarks/bench_faults.py (the 10-trials-per-service tally)."""

from __future__ import annotations

import signal
import threading
from dataclasses import dataclass
from typing import Any

from objnav.contracts.orchestrator import DetectorKind, EpisodeResult, EpisodeSpec, Policy
from objnav.testing import UpStack
from services.orchestrator.outputs import run_episode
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
