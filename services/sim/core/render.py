"""pybullet rendering at the protocol camera: RGB, metric planar depth, instance ids.

The EGL plugin (OpenGL on Mesa's llvmpipe here, a GPU where there is one) is loaded
before any shape is created, as pybullet requires; without it, pybullet's built-in
software renderer (``ER_TINY_RENDERER``) draws. The software renderer can stall on
triangles crossing the near plane, so the service runs it in a child process with a
time limit (:mod:`.render_worker`).
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np
import numpy.typing as npt

from objnav.contracts.common import Camera
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.core.agent import AgentState
from services.sim.core.assets import RenderAssets

NEAR_CLIP_M = 0.05
FAR_CLIP_M = 50.0
LIGHT_DIRECTION = (0.4, -0.3, 1.0)


class Backend(StrEnum):
    EGL = "egl"
    TINY = "tiny"


@dataclass(frozen=True)
class Observation:
    rgb: npt.NDArray[np.uint8]  # (H, W, 3)
    depth_m: npt.NDArray[np.float32]  # (H, W) planar metres, 0 = no reading
    semantic: npt.NDArray[np.int32]  # (H, W) instance ids, 0 = none


def camera_matrices(camera: Camera, state: AgentState, floor_z_m: float) -> tuple[list[float], list[float]]:
    """pybullet view and projection matrices of the agent's camera (tilt > 0 looks up)."""
    import pybullet as p

    eye = np.array([state.x_m, state.y_m, floor_z_m + camera.sensor_height_m])
    cy, sy = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    ct, st = math.cos(state.tilt_rad), math.sin(state.tilt_rad)
    forward = np.array([cy * ct, sy * ct, st])
    up = np.array([-cy * st, -sy * st, ct])
    view = p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist())
    vfov_deg = math.degrees(
        2 * math.atan(math.tan(math.radians(camera.hfov_deg) / 2) * camera.height_px / camera.width_px)
    )
    proj = p.computeProjectionMatrixFOV(vfov_deg, camera.width_px / camera.height_px, NEAR_CLIP_M, FAR_CLIP_M)
    return list(view), list(proj)


def depth_from_zbuffer(zbuffer: npt.NDArray[np.float32], camera: Camera) -> npt.NDArray[np.float32]:
    """OpenGL depth buffer -> planar metres; outside [min_depth_m, max_depth_m] -> 0 (no reading).

    float32 throughout: at 5 m the relative error is about 1e-5, far below a depth camera's."""
    near, far = np.float32(NEAR_CLIP_M), np.float32(FAR_CLIP_M)
    depth = (far * near) / (far - (far - near) * zbuffer.astype(np.float32, copy=False))
    depth[(depth < camera.min_depth_m) | (depth > camera.max_depth_m)] = 0.0
    return depth


def egl_plugin_path() -> str | None:
    spec = importlib.util.find_spec("eglRenderer")
    return spec.origin if spec is not None else None


class PybulletRenderer:
    """One pybullet DIRECT client holding one scene. Not thread-safe: callers serialise.

    With EGL, hold at most one per process: pybullet's EGL plugin shares its renderer
    between the clients of a process, and disconnecting one breaks the others (the next
    render draws nothing or segfaults). The service therefore renders each scene in its own
    child process (:class:`~.render_worker.IsolatedRenderer`).
    """

    def __init__(self, assets: RenderAssets, camera: Camera, backend: Backend) -> None:
        import pybullet as p

        self._p = p
        self.camera = camera
        self.floor_z_m = assets.floor_z_m
        self.backend = backend
        self.client = p.connect(p.DIRECT)
        if backend == Backend.EGL:
            path = egl_plugin_path()
            plugin = p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=self.client) if path else -1
            if plugin < 0:
                p.disconnect(self.client)
                raise ObjnavError(
                    SimError.RENDERER_UNAVAILABLE, "pybullet's EGL renderer plugin did not load"
                )
        lut = {-1: 0}
        for body in assets.bodies:
            shape = p.createVisualShape(p.GEOM_MESH, fileName=body.obj_path, physicsClientId=self.client)
            if shape < 0:
                raise ObjnavError(SimError.SCENE_FILE_INVALID, f"pybullet could not load {body.obj_path}")
            uid = p.createMultiBody(0, -1, shape, physicsClientId=self.client)
            lut[uid] = body.instance_id
        self._lut = np.zeros(max(lut) + 2, np.int32)
        for uid, instance in lut.items():
            self._lut[uid + 1] = instance
        self._identity = bool(np.array_equal(self._lut[1:], np.arange(len(self._lut) - 1)))
        self._renderer_flag = p.ER_BULLET_HARDWARE_OPENGL if backend == Backend.EGL else p.ER_TINY_RENDERER

    def render_raw(self, state: AgentState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The bare ``getCameraImage`` call (benchmarks compare against it)."""
        view, proj = camera_matrices(self.camera, state, self.floor_z_m)
        _, _, rgba, zbuf, seg = self._p.getCameraImage(
            self.camera.width_px,
            self.camera.height_px,
            view,
            proj,
            renderer=self._renderer_flag,
            lightDirection=LIGHT_DIRECTION,
            shadow=0,
            physicsClientId=self.client,
        )
        return rgba, zbuf, seg

    def render(self, state: AgentState) -> Observation:
        rgba, zbuf, seg = self.render_raw(state)
        h, w = self.camera.height_px, self.camera.width_px
        rgba_u8 = np.asarray(rgba, np.uint8).reshape(h, w, 4)
        rgb = np.asarray(cv2.cvtColor(rgba_u8, cv2.COLOR_RGBA2RGB), np.uint8)  # 10x numpy's
        depth = depth_from_zbuffer(np.asarray(zbuf, np.float32).reshape(h, w), self.camera)
        ids = np.asarray(seg, np.int32).reshape(h, w)
        # body uid == instance id when bodies were created in id order (then no lookup is needed);
        # ids run from -1 (background) to the largest uid created here, so the lookup needs no clipping
        semantic = np.maximum(ids, 0) if self._identity else np.take(self._lut, ids + 1)
        return Observation(rgb, depth, semantic)

    def close(self) -> None:
        with contextlib.suppress(Exception):  # already gone (process shutting down)
            self._p.disconnect(self.client)
