"""Hostile bodies against real service processes: time to refuse and peak memory (issue 20).

Each case starts a fresh service process (uvicorn, real redis-server), warms it up with a
small valid request on the same route, then sends one body and reads the process's memory
from /proc: ``peak_above_idle`` = VmHWM after the request - VmRSS before it (the most the
request can have added on top of an idle process). The baseline, measured in the same run,
is a legitimate body of about the route's full body limit (incompressible random data). The
"budget off" row runs the same JSON body against a planner whose JSON value budget is set out of
reach (``OBJNAV_PLANNER_MAX_JSON_VALUES``): what the edge cost before the budget, in the same run.

Target: a body within the route's limit never makes a service allocate more than 4x that
limit, nor take more than 1 s to refuse it.

    .venv/bin/python benchmarks/bench_bombs.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

from objnav import keys
from objnav.encoding import _PREFIX, ARRAY_MEDIA_TYPE, MAGIC, encode_array
from objnav.geometry import MapGeometry
from objnav.layout_map import MAP_PART, LayoutMap
from objnav.settings import MEBIBYTE
from objnav.store import Store, connect
from objnav.testing import RedisServer, ServiceProcess, free_port

BODY_LIMIT = 8 * MEBIBYTE  # the default max_body_bytes of the orchestrator and the planner
JSON_LIMIT = 4 * MEBIBYTE  # the default max_json_body_bytes
ARRAY = {"content-type": ARRAY_MEDIA_TYPE}
POSE = {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}


def forged(shape: list[int], dtype: str = "<f4") -> bytes:
    nbytes = np.dtype(dtype).itemsize * int(np.prod(shape, dtype=object))
    header = json.dumps({"dtype": dtype, "shape": shape, "nbytes": nbytes}).encode()
    return _PREFIX.pack(MAGIC, 1, 1, len(header)) + header + b"\x04\x22\x4d\x18"


def inline(map_blob: bytes) -> dict[str, object]:
    part = json.dumps({"pose": POSE, "goal": {"kind": "point", "cells": [[80, 90]]}})
    return {"files": {"request": (None, part), "map": ("map", map_blob, ARRAY_MEDIA_TYPE)}}


@dataclass
class Case:
    name: str
    service: str
    method: str
    path: str
    limit_bytes: int
    make: Callable[[], dict[str, object]]
    env: dict[str, str] = field(default_factory=dict)


def _cases() -> list[Case]:
    rng = np.random.default_rng(0)
    legit_depth = encode_array(rng.random((1400, 1400), dtype=np.float32))  # ~7.8 MB, incompressible
    cells = json.dumps(
        {"episode_id": "ep", "pose": POSE, "goal": {"kind": "point", "cells": [[80, 90]] * 400_000}}
    )
    scenes = ",".join(f"procgen:{seed}" for seed in range(20_000))
    # the worst body within both limits: 48,000 values (a 10,000-cell goal and 6,000 one-key
    # objects, the costliest value per byte) and a 3.3 MB string
    padded = json.dumps(
        {
            "episode_id": "ep",
            "pose": POSE,
            "goal": {"kind": "point", "cells": [[80, 90]] * 10_000},
            "pad": [{f"k{i}": i} for i in range(6_000)],
            "text": "x" * 3_300_000,
        }
    )
    json_headers = {"content-type": "application/json"}

    def chunked() -> Iterator[bytes]:
        block = b"\0" * 65536
        for _ in range(100 * 16):  # 100 MiB, never declared
            yield block

    return [
        Case(
            "baseline: random depth, 7.8 MB body",
            "orchestrator",
            "PUT",
            "/v1/frames/{n}/depth",
            BODY_LIMIT,
            lambda: {"content": legit_depth, "headers": ARRAY},
        ),
        Case(
            "forged header [2^31, 2^31]",
            "orchestrator",
            "PUT",
            "/v1/frames/{n}/depth",
            BODY_LIMIT,
            lambda: {"content": forged([2**31, 2**31]), "headers": ARRAY},
        ),
        Case(
            "forged header [4096, 4096] float64",
            "orchestrator",
            "PUT",
            "/v1/frames/{n}/depth",
            BODY_LIMIT,
            lambda: {"content": forged([4096, 4096], "<f8"), "headers": ARRAY},
        ),
        Case(
            "lz4 bomb 64 MiB depth (over the array cap)",
            "orchestrator",
            "PUT",
            "/v1/frames/{n}/depth",
            BODY_LIMIT,
            lambda: {"content": encode_array(np.zeros((4096, 4096), np.float32)), "headers": ARRAY},
        ),
        Case(
            "lz4 bomb 23 MB depth (within the cap: stored)",
            "orchestrator",
            "PUT",
            "/v1/frames/{n}/depth",
            BODY_LIMIT,
            lambda: {"content": encode_array(np.zeros((2400, 2400), np.float32)), "headers": ARRAY},
        ),
        Case(
            "100 MiB chunked body",
            "orchestrator",
            "PUT",
            "/v1/frames/{n}/depth",
            BODY_LIMIT,
            lambda: {"content": chunked(), "headers": ARRAY},
        ),
        Case(
            "20,000 listed scenes",
            "orchestrator",
            "POST",
            "/v1/runs",
            JSON_LIMIT,
            lambda: {"json": {"scenes": scenes}},
        ),
        Case(
            "planner inline: lz4 bomb (3, 4096, 4096)",
            "planner",
            "POST",
            "/v1/plan/inline",
            BODY_LIMIT,
            lambda: inline(encode_array(np.zeros((3, 4096, 4096), bool))),
        ),
        Case(
            "planner inline: forged (3, 2^20, 2^20)",
            "planner",
            "POST",
            "/v1/plan/inline",
            BODY_LIMIT,
            lambda: inline(forged([3, 2**20, 2**20], "|b1")),
        ),
        Case(
            "planner: 400,000 goal cells (3.6 MB JSON), value budget off (before)",
            "planner",
            "POST",
            "/v1/plan",
            JSON_LIMIT,
            lambda: {"content": cells, "headers": json_headers},
            {"OBJNAV_PLANNER_MAX_JSON_VALUES": str(10**9)},
        ),
        Case(
            "planner: 400,000 goal cells (3.6 MB JSON)",
            "planner",
            "POST",
            "/v1/plan",
            JSON_LIMIT,
            lambda: {"content": cells, "headers": json_headers},
        ),
        Case(
            "planner: 48,000 values and a 3.3 MB string (within both limits: parsed)",
            "planner",
            "POST",
            "/v1/plan",
            JSON_LIMIT,
            lambda: {"content": padded, "headers": json_headers},
        ),
    ]


def _memory_kib(pid: int) -> dict[str, int]:
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        name, _, value = line.partition(":")
        if name in {"VmRSS", "VmHWM"}:
            fields[name] = int(value.split()[0])
    return fields


def _measure(case: Case, redis_url: str, logs: Path, frame_no: int) -> tuple[int, str, float, float]:
    port = free_port()
    prefix = f"OBJNAV_{case.service.upper()}_"
    env = {f"{prefix}REDIS_URL": redis_url, **case.env}
    if case.service == "orchestrator":
        env[f"{prefix}SIM_URL"] = f"http://127.0.0.1:{free_port()}"  # nothing there
    proc = ServiceProcess(case.service, env, port, logs)
    try:
        proc.wait_responding()
        with httpx.Client(base_url=proc.url, timeout=60) as http:
            # warm up the same route with a small valid request
            if case.service == "orchestrator":
                http.put(
                    f"/v1/frames/warm{frame_no}/depth",
                    content=encode_array(np.ones((8, 8), np.float32)),
                    headers=ARRAY,
                )
            else:
                http.post(
                    "/v1/plan",
                    json={"episode_id": "ep", "pose": POSE, "goal": {"kind": "point", "cells": [[80, 90]]}},
                )
                http.post("/v1/plan/inline", **inline(encode_array(np.ones((3, 32, 32), bool))))  # type: ignore[arg-type]
            before = _memory_kib(proc.proc.pid)
            kwargs = case.make()
            start = time.perf_counter()
            response = http.request(case.method, case.path.format(n=f"f{frame_no}"), **kwargs)  # type: ignore[arg-type]
            elapsed_s = time.perf_counter() - start
            after = _memory_kib(proc.proc.pid)
        code = response.json().get("error", {}).get("code", "-") if response.status_code >= 400 else "-"
        peak_mib = (after["VmHWM"] - before["VmRSS"]) / 1024
        return response.status_code, code, elapsed_s, peak_mib
    finally:
        proc.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    redis = RedisServer()
    redis.start()
    store = Store(connect(redis.url), 600)
    layout = LayoutMap.empty(MapGeometry(160, 0.05))
    layout.explored[:] = True
    store.update_versioned(keys.episode("ep", MAP_PART), lambda _: layout.to_fields())
    rows = []
    try:
        with tempfile.TemporaryDirectory() as logs:
            frame_no = 0
            for case in _cases():
                runs = []
                for _ in range(args.repeats):
                    frame_no += 1
                    runs.append(_measure(case, redis.url, Path(logs), frame_no))
                status, code = runs[0][0], runs[0][1]
                time_ms = statistics.median(r[2] for r in runs) * 1000
                peak = statistics.median(r[3] for r in runs)
                rows.append((case, status, code, time_ms, peak))
    finally:
        redis.stop()
    baseline = rows[0]
    print("| case | service | answer | time ms | peak above idle MiB | x route limit | x baseline peak |")
    print("|---|---|---|---|---|---|---|")
    for case, status, code, time_ms, peak in rows:
        limit_mib = case.limit_bytes / MEBIBYTE
        print(
            f"| {case.name} | {case.service} | {status} {code} | {time_ms:.0f} | {peak:.1f} | "
            f"{peak / limit_mib:.2f} | {peak / max(baseline[4], 0.1):.2f} |"
        )
    print(
        f"(medians of {args.repeats} fresh processes per case; route limits: "
        f"body {BODY_LIMIT // MEBIBYTE} MiB, JSON {JSON_LIMIT // MEBIBYTE} MiB)"
    )


if __name__ == "__main__":
    main()
