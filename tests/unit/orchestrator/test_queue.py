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


def test_a_job_of_a_consumer_known_to_be_gone_is_taken_at_once(store: Store) -> None:
    queue = RunQueue(store, "run-d")
    queue.enqueue(_specs(2), {})
    held = queue.take("killed-worker", block_ms=100, claim_idle_ms=60_000)
    assert held is not None
    gone = {"killed-worker"}.__contains__
    # without the verdict, w2 gets the other (new) job; with it, the dead worker's one first
    taken = queue.take("w2", block_ms=50, claim_idle_ms=60_000, is_gone=gone)
    assert taken is not None and taken.episode_key == held.episode_key
    other = queue.take("w3", block_ms=50, claim_idle_ms=60_000, is_gone=gone)
    assert other is not None and other.episode_key != held.episode_key
    assert queue.take("w4", block_ms=50, claim_idle_ms=60_000, is_gone=gone) is None  # w2, w3 alive
    consumers = {c["name"].decode() for c in store.redis.xinfo_consumers(queue.jobs_key, "workers")}
    assert "killed-worker" not in consumers  # a gone consumer with nothing left is forgotten


def test_only_this_machines_exited_workers_are_judged_gone() -> None:
    import os
    import socket
    import subprocess
    import sys

    from services.orchestrator.runs import consumer_is_gone, consumer_name

    assert not consumer_is_gone(consumer_name())  # this process
    exited = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True)
    dead_pid = int(exited.stdout)
    assert consumer_is_gone(f"{socket.gethostname()}-{dead_pid}-1")
    assert not consumer_is_gone(f"another-host-{dead_pid}-1")  # never judged from here
    assert not consumer_is_gone(f"{socket.gethostname()}-{os.getpid()}-7")
    assert not consumer_is_gone("w2")
