"""The viewer in a real headless Chromium (Debian's package, driven by Playwright).

Real uvicorn services and redis-server; an llm-frontier episode runs through them (ground-truth
detector) while the browser watches its page; then a small run is posted and its page must list
the finished episodes, whose replay link shows a recorded frame. Screenshots of each page are
written to the test's tmp folder (printed).
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from objnav.contracts.orchestrator import DetectorKind, EpisodeResult, EpisodeSpec, Policy
from objnav.registry import SERVICES
from objnav.settings import ServiceName
from objnav.testing import RedisServer, ServiceProcess, free_port, wait_until
from services.orchestrator.outputs import run_episode
from services.orchestrator.settings import OrchestratorSettings
from services.orchestrator.wiring import http_ports

pytestmark = pytest.mark.integration
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
WATCH_S = 5.0
IMAGES_SHOWN = (
    "['frame', 'map'].every(id => { const i = document.getElementById(id); "
    "return i.complete && i.naturalWidth > 0; })"
)
UNUSED = (ServiceName.DETECTOR,)
"""Every detection here is ground truth (it runs inside the orchestrator's process)."""


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[dict[str, str], str]]:
    if not Path(CHROMIUM).exists():
        pytest.fail("Debian's chromium is not installed (scripts/bootstrap.sh installs it as root)")
    redis = RedisServer()
    redis.start()
    ports = {name.value: free_port() for name in SERVICES if name not in UNUSED}
    urls = {name: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    env: dict[str, str] = {}
    for spec in SERVICES.values():
        prefix = spec.settings_class().env_prefix()
        env[f"{prefix}REDIS_URL"] = redis.url
        for peer, url in urls.items():
            env[f"{prefix}{peer.upper()}_URL"] = url
    log_dir = tmp_path_factory.mktemp("viewer-logs")
    procs = [ServiceProcess(name, env, port, log_dir) for name, port in ports.items()]
    try:
        for proc in procs:
            proc.wait_responding(300)
            wait_until(
                lambda p=proc: httpx.get(f"{p.url}/readyz").status_code == 200, 300, f"{proc.name} ready"
            )
        yield urls, redis.url
    finally:
        for proc in procs:
            proc.stop()
        redis.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


def _settings(urls: dict[str, str], redis_url: str) -> OrchestratorSettings:
    return OrchestratorSettings(
        redis_url=redis_url,
        sim_url=urls["sim"],
        mapper_url=urls["mapper"],
        scorer_url=urls["scorer"],
        planner_url=urls["planner"],
    )


def _live_episode(orchestrator: str) -> str | None:
    listed = httpx.get(f"{orchestrator}/viewer/api/episodes").json()
    running = [e["episode_id"] for e in listed if not e["done"]]
    return running[0] if running else None


def test_the_live_page_shows_frame_map_and_scored_frontiers(
    stack: tuple[dict[str, str], str], browser: Any, tmp_path: Path
) -> None:
    urls, redis_url = stack
    orchestrator = urls["orchestrator"]
    spec = EpisodeSpec(
        scene="procgen:100000",
        goal="bed",
        policy=Policy.LLM_FRONTIER,
        detector=DetectorKind.GROUND_TRUTH,
        max_steps=120,
    )
    results: list[EpisodeResult] = []

    def episode() -> None:
        with http_ports(_settings(urls, redis_url), DetectorKind.GROUND_TRUTH) as wired:
            results.append(run_episode(wired, spec, out_dir=None, animate=False))

    thread = threading.Thread(target=episode)
    thread.start()
    try:
        wait_until(lambda: _live_episode(orchestrator) is not None, 120, "a live episode")
        episode_id = _live_episode(orchestrator)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(f"{orchestrator}/viewer/episodes/{episode_id}")
        page.wait_for_function("document.getElementById('frame').dataset.loaded", timeout=60_000)
        page.wait_for_function("document.getElementById('map').dataset.loaded", timeout=60_000)
        page.wait_for_selector("#frontiers tr[data-score]:not([data-score=''])", timeout=120_000)
        steps: list[int] = []
        started = time.monotonic()
        while time.monotonic() - started < WATCH_S and thread.is_alive():
            steps.append(int(page.evaluate("document.body.dataset.step")))
            time.sleep(0.1)
        page.wait_for_function(IMAGES_SHOWN, timeout=30_000)  # not between two pictures
        shot = tmp_path / "viewer_episode.png"
        page.screenshot(path=str(shot), full_page=True)
        print(f"screenshot: {shot}")
        page.close()
    finally:
        thread.join(timeout=600)
    elapsed = time.monotonic() - started
    distinct = len(set(steps))
    print(f"the page showed {distinct} steps in {min(elapsed, WATCH_S):.1f} s")
    assert distinct - 1 >= WATCH_S, f"{distinct} distinct steps in {WATCH_S} s: fewer than one a second"
    assert results and results[0].failure_reason is None


def test_the_run_page_lists_finished_episodes_with_replays(
    stack: tuple[dict[str, str], str], browser: Any, tmp_path: Path
) -> None:
    urls, _ = stack
    orchestrator = urls["orchestrator"]
    body = {
        "scenes": "procgen:100000",
        "goals": "bed,tv",
        "policies": ["nearest-frontier"],
        "detector": "ground-truth",
        "max_steps": 8,
    }
    created = httpx.post(f"{orchestrator}/v1/runs", json=body, timeout=60.0)
    assert created.status_code == 202, created.text
    run_id, total = created.json()["run_id"], created.json()["total"]

    def finished() -> bool:
        return bool(httpx.get(f"{orchestrator}/v1/runs/{run_id}").json()["finished"] >= total)

    wait_until(finished, 300, "the run finished", poll_s=0.5)
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    page.goto(f"{orchestrator}/viewer/runs/{run_id}")
    page.wait_for_function(f"document.querySelectorAll('#episodes tbody tr').length === {total}")
    assert page.locator("#summary table").count() >= 1
    assert "nearest-frontier" in page.inner_text("#summary")
    shot = tmp_path / "viewer_run.png"
    page.screenshot(path=str(shot), full_page=True)
    print(f"screenshot: {shot}")
    page.click("#episodes tbody tr:first-child a")
    page.wait_for_function("document.getElementById('frame').dataset.loaded", timeout=60_000)
    page.wait_for_function("document.getElementById('map').dataset.loaded", timeout=60_000)
    page.wait_for_function(IMAGES_SHOWN, timeout=30_000)
    assert page.is_visible("#replay")
    replay = tmp_path / "viewer_replay.png"
    page.screenshot(path=str(replay), full_page=True)
    print(f"screenshot: {replay}")
    page.close()
