"""Local process management without Docker: ``objnav up / status / down``.

``up`` starts a redis-server (unless ``OBJNAV_REDIS_URL`` names one) and every
service as a child process in its own session, writes a pid file per process
under the run directory (pid, start time, command, URL), waits for each
``/readyz``, and returns a table. ``down`` stops exactly the processes whose pid
files it finds *and* whose start time still matches (a reused pid is never
killed), then removes the pid files.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import httpx
import psutil

from objnav.registry import SERVICES, START_ORDER
from objnav.settings import ServiceName, StackSettings

REDIS = "redis"
POLL_S = 0.1
STOP_GRACE_S = 10.0


@dataclass
class ProcessRecord:
    name: str
    pid: int
    started_at: float
    url: str
    log: str
    cmd: list[str]


@dataclass
class ProcessStatus:
    name: str
    url: str
    pid: int | None
    alive: bool
    ready: bool
    reasons: list[str]


def _pid_file(run_dir: Path, name: str) -> Path:
    return run_dir / f"{name}.pid.json"


def _read_record(path: Path) -> ProcessRecord | None:
    try:
        return ProcessRecord(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        return None


def _is_ours(record: ProcessRecord) -> bool:
    try:
        proc = psutil.Process(record.pid)
        same_process = abs(proc.create_time() - record.started_at) < 1.0
        return bool(same_process and proc.status() != psutil.STATUS_ZOMBIE)
    except psutil.Error:
        return False


def _spawn(name: str, cmd: list[str], env: dict[str, str], url: str, run_dir: Path) -> ProcessRecord:
    log_path = run_dir / f"{name}.log"
    with log_path.open("ab") as log:
        proc = subprocess.Popen(
            cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    record = ProcessRecord(name, proc.pid, psutil.Process(proc.pid).create_time(), url, str(log_path), cmd)
    _pid_file(run_dir, name).write_text(json.dumps(asdict(record)))
    return record


def service_env(stack: StackSettings, redis_url: str) -> dict[str, dict[str, str]]:
    """Per-service environment: each service's Redis URL, port, and the URLs of its peers."""
    ports = {name: spec.settings_class()().resolved_port() for name, spec in SERVICES.items()}
    urls = {name: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    envs: dict[str, dict[str, str]] = {}
    for name, spec in SERVICES.items():
        prefix = spec.settings_class().env_prefix()
        env = {f"{prefix}REDIS_URL": redis_url, f"{prefix}PORT": str(ports[name])}
        if name in (ServiceName.ORCHESTRATOR, ServiceName.SCORER):
            for peer, url in urls.items():
                if peer != name:
                    env[f"{prefix}{peer.upper()}_URL"] = url
        envs[name] = env
    return envs


def _service_urls() -> dict[str, str]:
    return {
        name.value: f"http://127.0.0.1:{spec.settings_class()().resolved_port()}"
        for name, spec in SERVICES.items()
    }


def _redis_ready(url: str) -> tuple[bool, list[str]]:
    from objnav.store import connect

    client = connect(url, timeout_s=1.0)
    try:
        client.ping()
        return True, []
    except Exception as exc:
        return False, [f"redis: {exc}"]
    finally:
        client.close()


def _http_ready(url: str) -> tuple[bool, list[str]]:
    try:
        response = httpx.get(f"{url}/readyz", timeout=2.0)
    except httpx.HTTPError as exc:
        return False, [f"unreachable: {type(exc).__name__}"]
    try:
        reasons = list(response.json().get("reasons", []))
    except ValueError:
        reasons = [f"HTTP {response.status_code}"]
    return response.status_code == 200, reasons


def _wait_ready(record: ProcessRecord, check: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    reasons: list[str] = []
    while time.monotonic() < deadline:
        if not _is_ours(record):
            tail = Path(record.log).read_text(errors="replace")[-2000:]
            raise RuntimeError(f"{record.name} exited during start-up; log {record.log}:\n{tail}")
        ready, reasons = _redis_ready(check) if record.name == REDIS else _http_ready(check)
        if ready:
            return
        time.sleep(POLL_S)
    raise RuntimeError(f"{record.name} not ready after {timeout_s:.0f} s: {'; '.join(reasons)}")


def up(stack: StackSettings, names: Iterable[ServiceName] = START_ORDER) -> list[ProcessStatus]:
    run_dir = stack.run_dir.resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    redis_url = stack.managed_redis_url()
    if stack.redis_url is None:
        config = _redis_config(run_dir, stack)
        _start_once(
            REDIS,
            [stack.redis_server_bin, str(config), "--port", str(stack.redis_port), "--bind", "127.0.0.1",
             "--dir", str(run_dir), "--appendonly", "yes", "--save", ""],
            dict(os.environ), redacted(redis_url), redis_url, run_dir, stack.ready_timeout_s,
        )
    envs = service_env(stack, redis_url)
    urls = _service_urls()
    for name in names:
        env = {**os.environ, **envs[name]}
        cmd = [sys.executable, "-m", "objnav", "serve", name.value]
        _start_once(name.value, cmd, env, urls[name], urls[name], run_dir, stack.ready_timeout_s)
    return status(stack)


REDIS_CONFIG = "redis.conf"
"""The managed redis-server's config file in the run folder (mode 0600): its password, if any,
is read from there, never from its command line, which every user of the host sees in ``ps``."""


def _redis_config(run_dir: Path, stack: StackSettings) -> Path:
    path = run_dir / REDIS_CONFIG
    password = stack.redis_password.get_secret_value() if stack.redis_password else None
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.fchmod(fd, 0o600)  # an older file keeps its mode on O_CREAT: set it again
    with os.fdopen(fd, "w") as config:
        config.write("# written by objnav up\n" + (f"requirepass {password}\n" if password else ""))
    return path


def redacted(url: str) -> str:
    """``url`` with any password replaced by ``***`` (for pid files, tables and logs)."""
    scheme, sep, rest = url.partition("://")
    credentials, at, host = rest.rpartition("@")
    if not sep or not at:
        return url
    user, colon, _ = credentials.partition(":")
    return f"{scheme}://{user}{':***' if colon else ''}@{host}"


def _start_once(
    name: str, cmd: list[str], env: dict[str, str], url: str, check: str, run_dir: Path, timeout_s: float
) -> None:
    existing = _read_record(_pid_file(run_dir, name))
    if existing is not None and _is_ours(existing):
        return
    record = _spawn(name, cmd, env, url, run_dir)
    try:
        _wait_ready(record, check, timeout_s)
    except RuntimeError:
        _stop(record)
        _pid_file(run_dir, name).unlink(missing_ok=True)
        raise


def status(stack: StackSettings) -> list[ProcessStatus]:
    run_dir = stack.run_dir.resolve()
    rows: list[ProcessStatus] = []
    redis_record = _read_record(_pid_file(run_dir, REDIS))
    redis_url = stack.managed_redis_url()
    ready, reasons = _redis_ready(redis_url)
    rows.append(_row(REDIS, redacted(redis_url), redis_record, ready, reasons))
    for name, url in _service_urls().items():
        record = _read_record(_pid_file(run_dir, name))
        ready, reasons = _http_ready(url)
        rows.append(_row(name, url, record, ready, reasons))
    return rows


def _row(name: str, url: str, record: ProcessRecord | None, ready: bool, reasons: list[str]) -> ProcessStatus:
    alive = record is not None and _is_ours(record)
    return ProcessStatus(name, url, record.pid if record else None, alive, ready, reasons)


def _stop(record: ProcessRecord) -> None:
    if not _is_ours(record):
        return
    try:
        os.killpg(record.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        psutil.Process(record.pid).wait(timeout=STOP_GRACE_S)
    except psutil.TimeoutExpired:
        os.killpg(record.pid, signal.SIGKILL)
    except psutil.NoSuchProcess:
        pass


def down(stack: StackSettings) -> list[str]:
    """Stop the processes ``up`` started (services first, Redis last); return their names."""
    run_dir = stack.run_dir.resolve()
    stopped: list[str] = []
    for name in [*reversed([n.value for n in START_ORDER]), REDIS]:
        path = _pid_file(run_dir, name)
        record = _read_record(path)
        if record is None:
            continue
        if _is_ours(record):
            _stop(record)
            stopped.append(name)
        path.unlink(missing_ok=True)
    return stopped


def format_table(rows: list[ProcessStatus]) -> str:
    lines = [f"{'service':<13} {'pid':>7}  {'ready':<5}  {'url':<28} reasons"]
    for row in rows:
        pid = str(row.pid) if row.pid else "-"
        ready = "yes" if row.ready else "no"
        lines.append(f"{row.name:<13} {pid:>7}  {ready:<5}  {row.url:<28} {'; '.join(row.reasons)}")
    return "\n".join(lines)
