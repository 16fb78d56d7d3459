"""Real local servers for tests and benchmarks: a redis-server and uvicorn services on free ports.

Readiness is awaited by polling (Redis PING, HTTP ``/readyz``), never by sleeping
a fixed time.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx
import redis


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


def wait_until(predicate: object, timeout_s: float, what: str, poll_s: float = 0.05) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return
        time.sleep(poll_s)
    raise TimeoutError(f"{what} not reached within {timeout_s} s")


class RedisServer:
    """A redis-server child process on a fixed port (restartable on the same port)."""

    def __init__(self, port: int | None = None, binary: str | None = None) -> None:
        self.port = port or free_port()
        self.binary = binary or shutil.which("redis-server") or "redis-server"
        self.dir = tempfile.mkdtemp(prefix="objnav-redis-")
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self, timeout_s: float = 10.0) -> None:
        self.proc = subprocess.Popen(
            [self.binary, "--port", str(self.port), "--bind", "127.0.0.1", "--save", "",
             "--appendonly", "no", "--dir", self.dir],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        client = redis.Redis(port=self.port, socket_connect_timeout=0.5)

        def up() -> bool:
            try:
                return bool(client.ping())
            except redis.RedisError:
                return False

        wait_until(up, timeout_s, f"redis-server on port {self.port}")
        client.close()

    def kill(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None

    def stop(self) -> None:
        self.kill()
        shutil.rmtree(self.dir, ignore_errors=True)


@contextmanager
def redis_server() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    try:
        yield server
    finally:
        server.stop()


class ServiceProcess:
    """``python -m objnav serve <name>`` as a real uvicorn process."""

    def __init__(self, name: str, env: Mapping[str, str], port: int, log_dir: Path) -> None:
        self.name = name
        self.port = port
        self.url = f"http://127.0.0.1:{port}"
        self.log_path = log_dir / f"{name}.log"
        with self.log_path.open("wb") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "objnav", "serve", name, "--port", str(port)],
                env={**os.environ, **env}, stdout=log, stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    def wait_responding(self, timeout_s: float = 60.0) -> None:
        def responding() -> bool:
            if self.proc.poll() is not None:
                raise RuntimeError(f"{self.name} exited:\n{self.log_path.read_text()[-3000:]}")
            try:
                httpx.get(f"{self.url}/healthz", timeout=1.0)
                return True
            except httpx.HTTPError:
                return False

        wait_until(responding, timeout_s, f"{self.name} answering /healthz")

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


class UpStack:
    """The whole system as ``objnav up`` starts it, in its own run folder and on free ports:
    what fault tests and benchmarks kill and restart (``objnav up`` again restarts what is gone)."""

    def __init__(self, run_dir: Path, services: Mapping[str, str] | None = None) -> None:
        from objnav.registry import SERVICES

        self.run_dir = run_dir
        self.redis_port = free_port()
        self.ports = {name.value: free_port() for name in SERVICES}
        self.env = {
            "OBJNAV_RUN_DIR": str(run_dir),
            "OBJNAV_REDIS_PORT": str(self.redis_port),
            "OBJNAV_READY_TIMEOUT_S": "300",
            **{f"OBJNAV_{name.upper()}_PORT": str(port) for name, port in self.ports.items()},
            **(services or {}),
        }

    @property
    def redis_url(self) -> str:
        return f"redis://127.0.0.1:{self.redis_port}/0"

    def url(self, name: str) -> str:
        return f"http://127.0.0.1:{self.ports[name]}"

    def _objnav(self, command: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "objnav", command], env={**os.environ, **self.env},
            capture_output=True, text=True, timeout=timeout_s,
        )

    def up(self, timeout_s: float = 900.0) -> None:
        done = self._objnav("up", timeout_s)
        if done.returncode != 0:
            raise RuntimeError(f"objnav up failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")

    def down(self) -> None:
        self._objnav("down", 120.0)

    def pid(self, name: str) -> int:
        import json

        pid: int = json.loads((self.run_dir / f"{name}.pid.json").read_text())["pid"]
        return pid

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Signal a service (and the helpers of its process group, e.g. the sim's renderers)."""
        pid = self.pid(name)
        try:
            os.killpg(pid, sig)
        except ProcessLookupError:
            return
        import psutil

        def gone() -> bool:
            try:
                return bool(psutil.Process(pid).status() == psutil.STATUS_ZOMBIE)
            except psutil.Error:
                return True

        wait_until(gone, 30.0, f"{name} (pid {pid}) gone")
