"""The evaluation job queue on a real Redis: resumable, claimable, results written once."""

from __future__ import annotations

from objnav.store import Store
from services.orchestrator.queue import RunQueue


def _specs(n: int) -> list[dict[str, object]]:
    return [{"episode_key": f"procgen:{i}/bed/0/llm-frontier", "seed": i} for i in range(n)]


def test_enqueue_take_finish_and_resume(store: Store) -> None:
    queue = RunQueue(store, "run-a")
    assert queue.enqueue(_specs(3), {"policies": ["llm-frontier"]}) == 3
    assert queue.enqueue(_specs(3), {}) == 0  # already queued: nothing is added twice
    job = queue.take("w1", block_ms=100, claim_idle_ms=60_000)
    assert job is not None
    assert queue.finish(job, {"episode_key": job.episode_key, "success": True})
    assert queue.remaining() == 2
    # Re-running the same eval keeps the finished one and does not requeue the others.
    assert queue.enqueue(_specs(4), {}) == 1
    assert job.episode_key in queue.finished_keys()


def test_a_dead_workers_job_is_claimed_and_counted_once(store: Store) -> None:
    queue = RunQueue(store, "run-b")
    queue.enqueue(_specs(1), {})
    first = queue.take("dead-worker", block_ms=100, claim_idle_ms=60_000)
    assert first is not None
    assert queue.take("w2", block_ms=50, claim_idle_ms=60_000) is None  # held, not idle long enough
    again = queue.take("w2", block_ms=50, claim_idle_ms=0)
    assert again is not None and again.episode_key == first.episode_key
    assert queue.finish(again, {"n": 1}) is True
    assert queue.finish(first, {"n": 2}) is False  # the late original does not overwrite
    assert queue.results() == [{"n": 1}]
    assert queue.take("w3", block_ms=50, claim_idle_ms=0) is None


def test_runs_with_work_are_listed_until_retired(store: Store) -> None:
    from services.orchestrator.queue import active_runs

    queue = RunQueue(store, "run-c")
    queue.enqueue(_specs(1), {})
    assert "run-c" in active_runs(store.redis)
    assert queue.retire_if_done() is False
    job = queue.take("w", block_ms=50, claim_idle_ms=60_000)
    assert job is not None
    queue.finish(job, {})
    assert queue.retire_if_done() is True
    assert "run-c" not in active_runs(store.redis)
