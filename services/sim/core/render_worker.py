"""A renderer in a child process, so that a render that overruns its time limit can be killed.

The child (``python -m services.sim.core.render_worker``) owns one pybullet client and one
scene; frames come back through shared memory (no pickling of 3.7 MB per frame), commands
and replies are JSON lines on the child's stdin and a private copy of its stdout (pybullet
prints to file descriptor 1, so the child points that at stderr). On a timeout the child is
killed, the call raises ``RENDER_TIMEOUT``, and the next call starts a fresh child.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import subprocess
import sys
from dataclasses import asdict
from multiprocessing import resource_tracker
from multiprocessing.shared_memory import SharedMemory
from typing import IO, Any

import numpy as np

from objnav.child import PROJECT_ROOT, module_command
from objnav.contracts.common import Camera
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.agent import AgentState
from services.sim.core.assets import Body, RenderAssets
from services.sim.core.render import Backend, Observation


def _views(buf: Any, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h, w = camera.height_px, camera.width_px
    rgb = np.ndarray((h, w, 3), np.uint8, buffer=buf, offset=0)
    depth = np.ndarray((h, w), np.float32, buffer=buf, offset=h * w * 3)
    semantic = np.ndarray((h, w), np.int32, buffer=buf, offset=h * w * 7)
    return rgb, depth, semantic


def frame_bytes(camera: Camera) -> int:
    return camera.height_px * camera.width_px * 11


def _child_main() -> None:
    from services.sim.core.render import PybulletRenderer

    replies = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # pybullet's prints go to stderr, not into the replies
    config = json.loads(sys.stdin.readline())
    camera = Camera(**config["camera"])
    assets = RenderAssets(
        config["directory"], tuple(Body(**b) for b in config["bodies"]), config["floor_z_m"]
    )
    shm = SharedMemory(name=config["shm"])
    # Python 3.11 registers attached segments too, and would unlink the parent's on exit
    resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
    rgb, depth, semantic = _views(shm.buf, camera)
    try:
        renderer = PybulletRenderer(assets, camera, Backend(config["backend"]))
        replies.write('["ready"]\n')
        for line in sys.stdin:
            obs = renderer.render(AgentState(*json.loads(line)))
            rgb[...], depth[...], semantic[...] = obs.rgb, obs.depth_m, obs.semantic
            replies.write('["ok"]\n')
    except ObjnavError as exc:
        replies.write(json.dumps(["error", exc.code, exc.message]) + "\n")
    finally:
        del rgb, depth, semantic
        shm.close()


class IsolatedRenderer:
    """Same ``render`` as :class:`~.render.PybulletRenderer`, with a per-call time limit."""

    def __init__(
        self,
        assets: RenderAssets,
        camera: Camera,
        backend: Backend,
        timeout_s: float,
        startup_timeout_s: float = 120.0,
        log: IO[bytes] | None = None,
    ) -> None:
        self.assets, self.camera, self.backend = assets, camera, backend
        self.timeout_s, self.startup_timeout_s = timeout_s, startup_timeout_s
        self._shm = SharedMemory(create=True, size=frame_bytes(camera))
        self._proc: subprocess.Popen[bytes] | None = None
        self._log = log
        self._closed = False
        self.restarts = 0

    def _start(self) -> None:
        self._proc = subprocess.Popen(
            module_command("services.sim.core.render_worker"),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log or subprocess.DEVNULL,
            cwd=str(PROJECT_ROOT),
        )
        config = {
            "camera": self.camera.model_dump(),
            "directory": self.assets.directory,
            "bodies": [asdict(b) for b in self.assets.bodies],
            "floor_z_m": self.assets.floor_z_m,
            "backend": self.backend.value,
            "shm": self._shm.name,
        }
        self._send(config)
        self._expect("ready", self.startup_timeout_s, "starting the renderer")

    def _send(self, message: Any) -> None:
        assert self._proc is not None and self._proc.stdin is not None
        try:
            self._proc.stdin.write((json.dumps(message) + "\n").encode())
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self._kill()
            raise ObjnavError(
                SimError.RENDERER_UNAVAILABLE, "renderer process is gone; restarting it"
            ) from None

    def _expect(self, kind: str, timeout_s: float, what: str) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        ready, _, _ = select.select([self._proc.stdout], [], [], timeout_s)
        if not ready:
            self._kill()
            raise ObjnavError(
                SimError.RENDER_TIMEOUT,
                f"{what} took longer than {timeout_s:g} s; the renderer was restarted",
                timeout_s=timeout_s,
                backend=self.backend.value,
            )
        line = self._proc.stdout.readline()
        if not line:
            self._kill()
            raise ObjnavError(SimError.RENDERER_UNAVAILABLE, f"renderer process died while {what}")
        reply = json.loads(line)
        if reply[0] == "error":
            self._kill()
            raise ObjnavError(reply[1], f"renderer: {reply[2]}")
        if reply[0] != kind:
            self._kill()
            raise ObjnavError(SimError.RENDERER_UNAVAILABLE, f"renderer answered {reply[0]!r} to {what}")

    def render(self, state: AgentState) -> Observation:
        if self._closed:
            raise ObjnavError(SimError.RENDERER_UNAVAILABLE, "the scene was unloaded meanwhile; retry")
        if self._proc is None or self._proc.poll() is not None:
            self._start()
        self._send([state.x_m, state.y_m, state.yaw_rad, state.tilt_rad])
        self._expect("ok", self.timeout_s, "rendering a frame")
        rgb, depth, semantic = _views(self._shm.buf, self.camera)
        obs = Observation(rgb.copy(), depth.copy(), semantic.copy())
        del rgb, depth, semantic
        return obs

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def suspend(self) -> None:
        """Stop the child process (its memory goes back to the system); the next render starts a
        fresh one on the same scene. Callers serialise this with ``render``."""
        if self._proc is not None and not self._closed:
            self._stop_child()

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait(timeout=10)
            for stream in (self._proc.stdin, self._proc.stdout):
                if stream is not None:
                    stream.close()
            self.restarts += 1
        self._proc = None

    def _stop_child(self) -> None:
        if self._proc is not None:
            if self._proc.stdin is not None:
                self._proc.stdin.close()  # the child's loop ends at end of input
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=10)
            if self._proc.stdout is not None:
                self._proc.stdout.close()
        self._proc = None

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop_child()
        self._shm.close()
        with contextlib.suppress(FileNotFoundError):
            self._shm.unlink()


if __name__ == "__main__":
    _child_main()
