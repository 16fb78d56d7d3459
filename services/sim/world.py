"""The simulator in-process: scenes (built and cached per process from their id), episodes,
frames and metrics. No HTTP and no Redis here: the app and the in-process client both
drive this class, the app keeping episode state in Redis, the local client in memory.
"""

from __future__ import annotations

import logging
import math
import shutil
import subprocess
import sys
import tempfile
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from objnav.contracts.common import AGENT_HEIGHT_M, AGENT_RADIUS_M, GOAL_CATEGORIES, Action, Camera
from objnav.contracts.gibson import GIBSON_PREFIX
from objnav.contracts.sim import (
    EpisodeMetrics,
    EpisodeStep,
    ObjectInfo,
    RoomInfo,
    SceneInfo,
    ScenePose,
    SimError,
    check_scene_id,
)
from objnav.errors import ObjnavError
from objnav.grids import Float64Grid
from services.sim.core import episode as ep
from services.sim.core.agent import AgentState, episode_pose
from services.sim.core.assets import export_assets
from services.sim.core.geodesic import below_sight, distance_at, goal_field
from services.sim.core.meshes import BUILDERS
from services.sim.core.navgrid import NavGrid, build_navgrid
from services.sim.core.procgen import generate_house, parse_seed
from services.sim.core.render import Backend, Observation, PybulletRenderer
from services.sim.core.render_worker import IsolatedRenderer
from services.sim.core.scene import FILE_PREFIX, PROCGEN_PREFIX, Scene
from services.sim.core.topdown import draw_topdown
from services.sim.settings import SimSettings

log = logging.getLogger("objnav.sim")


class Renderer(Protocol):
    def render(self, state: AgentState) -> Observation: ...
    def close(self) -> None: ...


_PROBE = (
    "import importlib.util, sys, pybullet as p\n"
    "spec = importlib.util.find_spec('eglRenderer')\n"
    "path = spec.origin if spec else None\n"
    "c = p.connect(p.DIRECT)\n"
    "sys.exit(0 if path and p.loadPlugin(path, '_eglRendererPlugin', physicsClientId=c) >= 0 else 3)\n"
)
PROBE_TIMEOUT_S = 60.0


def probe_backend(requested: str) -> Backend:
    """The backend this machine can use: EGL if requested or auto and its plugin loads.

    The probe runs in a child process: loading and unloading the EGL plugin here would
    disturb renderers this process creates later (see :class:`PybulletRenderer`)."""
    if requested == "tiny":
        return Backend.TINY
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE], capture_output=True, timeout=PROBE_TIMEOUT_S, check=False
        )
        ok = done.returncode == 0
    except subprocess.TimeoutExpired:
        ok = False
    if ok:
        return Backend.EGL
    if requested == "egl":
        raise ObjnavError(
            SimError.RENDERER_UNAVAILABLE, "OBJNAV_SIM_RENDERER=egl but the EGL plugin did not load"
        )
    log.warning("EGL renderer plugin unavailable; using pybullet's software renderer")
    return Backend.TINY


def load_scene(scene_id: str, scene_dir: Path) -> Scene:
    check_scene_id(scene_id)
    if scene_id.startswith(PROCGEN_PREFIX):
        try:
            return generate_house(parse_seed(scene_id))
        except ValueError as exc:
            raise ObjnavError(SimError.UNKNOWN_SCENE, str(exc), scene=scene_id) from None
    if scene_id.startswith(FILE_PREFIX):
        from services.sim.core.meshfile import load_scene_file

        return load_scene_file(scene_id, scene_dir)
    if scene_id.startswith(GIBSON_PREFIX):
        from services.sim.gibson.scenes import load_gibson_scene

        return load_gibson_scene(scene_id)
    raise ObjnavError(
        SimError.UNKNOWN_SCENE,
        f"unknown scene {scene_id!r}: use procgen:<seed>, file:<name> or gibson:<House>",
        scene=scene_id,
    )


@dataclass
class LoadedScene:
    scene: Scene
    nav: NavGrid
    renderer: Renderer
    asset_dir: Path
    sensor_height_m: float = AGENT_HEIGHT_M
    lock: threading.Lock = field(default_factory=threading.Lock)
    _fields: dict[str, tuple[npt.NDArray[np.bool_], Float64Grid]] = field(default_factory=dict)

    def goal(self, goal: str) -> tuple[npt.NDArray[np.bool_], Float64Grid]:
        """The goal's view points and geodesic field (cached); typed 422s for bad goals."""
        if goal not in self._fields:
            instances = self.scene.instances_of(goal)
            if not instances:
                known = goal in GOAL_CATEGORIES or goal in BUILDERS
                raise ObjnavError(
                    SimError.GOAL_NOT_IN_SCENE if known else SimError.UNKNOWN_GOAL,
                    f"{self.scene.scene_id} holds no {goal!r}"
                    if known
                    else f"unknown goal category {goal!r}",
                    scene=self.scene.scene_id,
                    goal=goal,
                    categories=sorted(self.scene.categories()),
                )
            if self.scene.task is not None:  # a scene's own protocol (e.g. Gibson's goal regions)
                self._fields[goal] = self.scene.task.goal_field(goal, instances)
                return self._fields[goal]
            see_over = below_sight(self.scene.objects, self.sensor_height_m)
            self._fields[goal] = goal_field(self.nav, instances, see_over)
        return self._fields[goal]

    def render(self, state: AgentState) -> Observation:
        with self.lock:
            return self.renderer.render(state)

    def suspend_renderer(self) -> None:
        """Free the renderer's process, if it has one, until the next frame of this scene."""
        suspend = getattr(self.renderer, "suspend", None)
        if suspend is not None and getattr(self.renderer, "running", False):
            with self.lock:  # the frame being rendered finishes first
                suspend()

    def close(self) -> None:
        with self.lock:  # an evicted scene finishes the frame it is rendering first
            self.renderer.close()
        shutil.rmtree(self.asset_dir, ignore_errors=True)


class World:
    def __init__(self, settings: SimSettings, camera: Camera | None = None) -> None:
        self.settings = settings
        self.camera = camera or Camera()
        self.backend = probe_backend(settings.renderer)
        self.isolated = settings.isolate_renderer == "always"
        if not self.isolated and self.backend == Backend.EGL and settings.scene_cache_size > 1:
            raise ValueError(
                "an in-process EGL renderer holds one scene per process: "
                "set OBJNAV_SIM_SCENE_CACHE_SIZE=1 or OBJNAV_SIM_ISOLATE_RENDERER=always"
            )
        self._scenes: OrderedDict[str, LoadedScene] = OrderedDict()
        self._lock = threading.Lock()

    def info(self) -> dict[str, Any]:
        return {
            "renderer": self.backend.value,
            "isolated_renderer": self.isolated,
            "render_timeout_s": self.settings.render_timeout_s,
            "scenes_loaded": list(self._scenes),
        }

    # -- scenes ---------------------------------------------------------------
    def scene(self, scene_id: str) -> LoadedScene:
        with self._lock:
            if scene_id in self._scenes:
                self._scenes.move_to_end(scene_id)
                self._park_renderers()
                return self._scenes[scene_id]
        loaded = self._load(scene_id)
        with self._lock:
            if scene_id in self._scenes:  # another thread loaded it meanwhile
                loaded.close()
                return self._scenes[scene_id]
            self._scenes[scene_id] = loaded
            while len(self._scenes) > self.settings.scene_cache_size:
                _, old = self._scenes.popitem(last=False)
                old.close()
            self._park_renderers()
            return loaded

    def _park_renderers(self) -> None:
        """Only the most recently used scenes keep a render process (each holds ~0.5 GB)."""
        for old in list(self._scenes.values())[: -self.settings.render_workers]:
            old.suspend_renderer()

    def _load(self, scene_id: str) -> LoadedScene:
        scene = load_scene(scene_id, self.settings.scene_dir)
        if scene.task is not None:
            nav = scene.task.navgrid
        else:
            nav = build_navgrid(scene, AGENT_RADIUS_M, AGENT_HEIGHT_M)
        asset_dir = Path(tempfile.mkdtemp(prefix="objnav-sim-"))
        assets = export_assets(scene, asset_dir)
        renderer: Renderer
        if self.isolated:
            renderer = IsolatedRenderer(assets, self.camera, self.backend, self.settings.render_timeout_s)
        else:
            renderer = PybulletRenderer(assets, self.camera, self.backend)
        return LoadedScene(scene, nav, renderer, asset_dir, self.camera.sensor_height_m)

    def scene_info(self, scene_id: str) -> SceneInfo:
        loaded = self.scene(scene_id)
        scene = loaded.scene
        goals = []
        for goal in GOAL_CATEGORIES:
            if scene.instances_of(goal) and np.isfinite(loaded.goal(goal)[1]).any():
                goals.append(goal)
        return SceneInfo(
            scene=scene_id,
            kind=scene_id.split(":", 1)[0],
            rooms=[
                RoomInfo(
                    index=r.index, kind=r.kind, area_m2=round(r.area_m2, 3), polygon_xy_m=list(r.polygon_xy)
                )
                for r in scene.rooms
            ],
            objects=[
                ObjectInfo(
                    instance_id=o.instance_id,
                    category=o.category,
                    room_index=o.room_index,
                    center_xyz_m=(*o.box.center_xy, o.box.base_z_m + o.box.size_m[2] / 2),
                    size_m=o.box.size_m,
                    yaw_rad=o.box.yaw_rad,
                )
                for o in scene.objects
            ],
            categories=scene.categories(),
            goal_categories=goals,
            navigable_area_m2=round(loaded.nav.navigable_area_m2(), 3),
            bounds_xy_m=scene.bounds_xy(),
        )

    # -- episodes -------------------------------------------------------------
    def new_episode(
        self, episode_id: str, scene_id: str, goal: str, index: int, start: AgentState | None = None
    ) -> ep.EpisodeState:
        loaded = self.scene(scene_id)
        _, field_m = loaded.goal(goal)
        s = self.settings
        if start is not None:  # a given start (an episode file's) is kept as given, once checked
            check_start(loaded, field_m, goal, start)
        elif loaded.scene.task is not None:
            start = loaded.scene.task.sample_start(loaded.nav, field_m, scene_id, goal, index)
        else:
            start = ep.sample_start(
                loaded.nav, field_m, scene_id, goal, index, s.min_start_distance_m, s.max_start_distance_m
            )
        shortest = distance_at(field_m, loaded.nav.frame, start.x_m, start.y_m)
        return ep.EpisodeState(
            episode_id, scene_id, goal, index, start, start, shortest, path_xy=((start.x_m, start.y_m),)
        )

    def advance(self, state: ep.EpisodeState, action: Action) -> tuple[ep.EpisodeState, bool]:
        return ep.advance(state, action, self.scene(state.scene_id).nav, self.settings.max_episode_steps)

    def observe(self, state: ep.EpisodeState) -> Observation:
        return self.scene(state.scene_id).render(state.agent)

    def step_response(
        self, state: ep.EpisodeState, frame_key: str, action: Action | None, collided: bool
    ) -> EpisodeStep:
        return EpisodeStep(
            episode_id=state.episode_id,
            scene=state.scene_id,
            goal=state.goal,
            step=state.step,
            action=action,
            pose=episode_pose(state.start, state.agent),
            collided=collided,
            done=state.done,
            frame_key=frame_key,
            camera=self.camera,
        )

    def frame_meta(self, state: ep.EpisodeState, obs: Observation) -> dict[str, Any]:
        scene = self.scene(state.scene_id).scene
        by_id = {o.instance_id: o.category for o in scene.objects}
        counts = np.bincount(obs.semantic.ravel(), minlength=1)  # ids are small: faster than unique
        visible = [int(i) for i in np.flatnonzero(counts) if i != 0]
        return {
            "episode_id": state.episode_id,
            "step": state.step,
            "pose": episode_pose(state.start, state.agent).model_dump(),
            "camera": self.camera.model_dump(),
            "instance_categories": {str(i): by_id[i] for i in visible if i in by_id},
            "source": f"sim:{state.scene_id}",
        }

    def metrics(self, state: ep.EpisodeState) -> EpisodeMetrics:
        loaded = self.scene(state.scene_id)
        task = loaded.scene.task
        field_m = loaded.goal(state.goal)[1]
        m = (task.metrics if task is not None else ep.metrics)(state, field_m, loaded.nav)
        return EpisodeMetrics(
            episode_id=state.episode_id,
            scene=state.scene_id,
            goal=state.goal,
            episode_index=state.episode_index,
            steps=state.step,
            done=state.done,
            stopped=state.stopped,
            success=m.success,
            spl=m.spl,
            distance_to_goal_m=m.distance_to_goal_m,
            geodesic_start_m=state.geodesic_start_m,
            path_length_m=state.path_length_m,
            collisions=state.collisions,
            **({"protocol": task.protocol} if task is not None else {}),
            start_scene=scene_pose_of(state.start),
        )

    def topdown(self, state: ep.EpisodeState) -> npt.NDArray[np.uint8]:
        loaded = self.scene(state.scene_id)
        points, _ = loaded.goal(state.goal)
        return draw_topdown(
            loaded.scene, loaded.nav, state.goal, points, list(state.path_xy), state.agent.yaw_rad
        )

    def close(self) -> None:
        with self._lock:
            for loaded in self._scenes.values():
                loaded.close()
            self._scenes.clear()


def agent_state_of(start: ScenePose | None) -> AgentState | None:
    """A contract's scene-frame start as the simulator's agent state (level camera)."""
    return None if start is None else AgentState(start.x_m, start.y_m, start.yaw_rad)


def scene_pose_of(state: AgentState) -> ScenePose:
    return ScenePose(x_m=state.x_m, y_m=state.y_m, yaw_rad=state.yaw_rad)


def check_start(loaded: LoadedScene, field_m: Float64Grid, goal: str, start: AgentState) -> None:
    """Typed 422s for an explicit start the episode could not run from."""
    scene_id = loaded.scene.scene_id
    where = {"scene": scene_id, "x_m": start.x_m, "y_m": start.y_m}
    if not all(math.isfinite(v) for v in (start.x_m, start.y_m, start.yaw_rad, start.tilt_rad)):
        raise ObjnavError(SimError.START_NOT_NAVIGABLE, "the start must be finite numbers", **where)
    if not loaded.nav.is_navigable_xy(start.x_m, start.y_m):
        raise ObjnavError(
            SimError.START_NOT_NAVIGABLE,
            f"start ({start.x_m:.3f}, {start.y_m:.3f}) m is off the navigable floor of {scene_id}",
            **where,
        )
    if not math.isfinite(distance_at(field_m, loaded.nav.frame, start.x_m, start.y_m)):
        raise ObjnavError(
            SimError.GOAL_UNREACHABLE_FROM_START,
            f"no {goal!r} of {scene_id} is reachable from the start ({start.x_m:.3f}, {start.y_m:.3f}) m",
            goal=goal,
            **where,
        )


def frame_id(episode_id: str, step: int) -> str:
    return f"{episode_id}-s{step:04d}"


def step_mismatch(episode_id: str, given: int, current: int) -> ObjnavError:
    return ObjnavError(
        SimError.STEP_MISMATCH,
        f"episode {episode_id!r} is at step {current}: an action for step {given} is neither the next "
        "one nor a replay of the last",
        episode_id=episode_id,
        step=given,
        current_step=current,
    )
