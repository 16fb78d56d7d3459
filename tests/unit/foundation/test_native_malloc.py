"""glibc's malloc tuned for services: a worker thread's requests reuse freed frames' pages."""

from __future__ import annotations

import argparse
import subprocess
import sys
import textwrap
from typing import Any

import pytest

from objnav import cli
from objnav.native import keep_freed_memory

# One request's pattern on a service's worker thread: copy a frame and a map, derive new
# arrays from them, free everything at the end. Prints the page faults per request.
_REQUESTS = textwrap.dedent(
    """
    import resource, sys
    from concurrent.futures import ThreadPoolExecutor
    import numpy as np
    from objnav.native import keep_freed_memory
    if sys.argv[1] == "tuned":
        assert keep_freed_memory(32 << 20, 64 << 20)
    frames = [np.ones((480, 640, 3), np.uint8), np.ones((480, 640), np.float32)]
    frames.append(np.ones((960, 960, 3), np.uint8))
    def request(_):
        copies = [f.copy() for f in frames]
        return sum(int((c + 1).ravel()[0]) for c in copies)
    with ThreadPoolExecutor(1) as pool:
        list(pool.map(request, range(8)))
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        list(pool.map(request, range(40)))
        print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 40)
    """
)


def _faults_per_request(mode: str) -> float:
    done = subprocess.run(
        [sys.executable, "-c", _REQUESTS, mode], capture_output=True, text=True, timeout=120, check=True
    )
    return float(done.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_worker_threads_requests_reuse_the_pages_the_last_one_freed() -> None:
    default = _faults_per_request("default")
    tuned = _faults_per_request("tuned")
    # glibc's defaults give a thread's freed heap back, so each request faults ~2,400 pages in again
    assert default > 500, default
    assert tuned < default / 20, (tuned, default)


def test_a_zero_threshold_keeps_glibcs_defaults() -> None:
    assert keep_freed_memory(0, 64 << 20) is False
    assert keep_freed_memory(32 << 20, 0) is False


def test_serve_tunes_malloc_from_the_services_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[tuple[int, int]] = []
    monkeypatch.setattr("objnav.native.keep_freed_memory", lambda mmap, trim: seen.append((mmap, trim)))
    monkeypatch.setattr("uvicorn.run", lambda *args, **kwargs: None)
    monkeypatch.setenv("OBJNAV_PLANNER_MALLOC_MMAP_THRESHOLD_MIB", "16")
    monkeypatch.setenv("OBJNAV_PLANNER_MALLOC_TRIM_THRESHOLD_MIB", "48")
    args: Any = argparse.Namespace(service="planner", host=None, port=None)
    assert cli._serve(args) == 0
    assert seen == [(16 << 20, 48 << 20)]
