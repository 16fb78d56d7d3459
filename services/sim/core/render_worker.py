"""A renderer in a child process, so that a render that overruns its time limit can be killed.

The child owns the pybullet client; frames come back through shared memory (no pickling
of the 3.7 MB of arrays per frame). On a timeout the child is killed, the call raises
``RENDER_TIMEOUT`` and the next call starts a fresh child.
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from objnav.contracts.common import Camera
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.agent import AgentState
from services.sim.core.assets import RenderAssets
from services.sim.core.render import Backend, Observation, PybulletRenderer


def _views(buf: Any, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h, w = camera.height_px, camera.width_px
    rgb = np.ndarray((h, w, 3), np.uint8, buffer=buf, offset=0)
    depth = np.ndarray((h, w), np.float32, buffer=buf, offset=h * w * 3)
    semantic = np.ndarray((h, w), np.int32, buffer=buf, offset=h * w * 7)
    return rgb, depth, semantic


def frame_bytes(camera: Camera) -> int:
    return camera.height_px * camera.width_px * 11


def _serve(conn: Connection, assets: RenderAssets, camera: Camera, backend: Backend, shm_name: str) -> None:
    shm = SharedMemory(name=shm_name)
    rgb, depth, semantic = _views(shm.buf, camera)
    try:
        renderer = PybulletRenderer(assets, camera, backend)
        conn.send(("ready", None))
        while True:
            message = conn.recv()
            if message is None:
                break
            obs = renderer.render(AgentState(*message))
            rgb[...], depth[...], semantic[...] = obs.rgb, obs.depth_m, obs.semantic
            conn.send(("ok", None))
    except (EOFError, KeyboardInterrupt):
        pass
    except ObjnavError as exc:
        conn.send(("error", (exc.code, exc.message)))
    except Exception:
        conn.send(("error", (SimError.RENDERER_UNAVAILABLE.value, traceback.format_exc(limit=3))))
    finally:
        del rgb, depth, semantic
        shm.close()


class IsolatedRenderer:
    """Same ``render`` as :class:`PybulletRenderer`, with a per-call time limit."""

    def __init__(
        self,
        assets: RenderAssets,
        camera: Camera,
        backend: Backend,
        timeout_s: float,
        startup_timeout_s: float = 120.0,
    ) -> None:
        self.assets, self.camera, self.backend = assets, camera, backend
        self.timeout_s, self.startup_timeout_s = timeout_s, startup_timeout_s
        self._ctx = mp.get_context("spawn")
        self._shm = SharedMemory(create=True, size=frame_bytes(camera))
        self._proc: Any = None
        self._conn: Connection | None = None
        self.restarts = 0

    def _start(self) -> None:
        parent, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(
            target=_serve,
            args=(child, self.assets, self.camera, self.backend, self._shm.name),
            daemon=True,
        )
        self._proc.start()
        child.close()
        self._conn = parent
        self._expect("ready", self.startup_timeout_s, "starting the renderer")

    def _expect(self, kind: str, timeout_s: float, what: str) -> None:
        assert self._conn is not None
        if not self._conn.poll(timeout_s):
            self._kill()
            raise ObjnavError(
                SimError.RENDER_TIMEOUT,
                f"{what} took longer than {timeout_s:.1f} s; the renderer was restarted",
                timeout_s=timeout_s,
                backend=self.backend.value,
            )
        try:
            status, payload = self._conn.recv()
        except EOFError:
            self._kill()
            raise ObjnavError(SimError.RENDERER_UNAVAILABLE, f"renderer process died while {what}") from None
        if status == "error":
            self._kill()
            raise ObjnavError(payload[0], f"renderer: {payload[1]}")
        if status != kind:
            raise ObjnavError(SimError.RENDERER_UNAVAILABLE, f"renderer answered {status!r} to {what}")

    def render(self, state: AgentState) -> Observation:
        if self._proc is None or not self._proc.is_alive():
            self._start()
        assert self._conn is not None
        self._conn.send((state.x_m, state.y_m, state.yaw_rad, state.tilt_rad))
        self._expect("ok", self.timeout_s, "rendering a frame")
        rgb, depth, semantic = _views(self._shm.buf, self.camera)
        obs = Observation(rgb.copy(), depth.copy(), semantic.copy())
        del rgb, depth, semantic
        return obs

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join(timeout=5)
            self.restarts += 1
        self._proc, self._conn = None, None

    def close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.send(None)
                self._proc.join(timeout=2)
            except (BrokenPipeError, OSError):
                pass
        if self._proc is not None and self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=5)
        self._proc, self._conn = None, None
        self._shm.close()
        self._shm.unlink()
