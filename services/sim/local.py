"""The simulator in-process: the same methods and return types as :class:`objnav.clients.sim.SimClient`.

Episode state stays in memory. Frames go to a :class:`~objnav.store.Store` when one is
given (the same keys and meta the service writes, so the rest of the loop reads them
unchanged); without one they stay in memory (:meth:`LocalSimClient.frame`).
"""

from __future__ import annotations

import threading
import uuid
from collections import OrderedDict
from typing import Any

from objnav import keys
from objnav.contracts.common import Action
from objnav.contracts.sim import (
    CreateEpisodeRequest,
    EpisodeMetrics,
    EpisodeStep,
    SceneInfo,
    ScenePose,
    SimError,
)
from objnav.errors import KeyNotFoundError, ObjnavError
from objnav.map_picture import encode_png
from objnav.store import Store
from services.sim.core.episode import EpisodeState
from services.sim.core.render import Observation
from services.sim.settings import SimSettings
from services.sim.world import World, agent_state_of, frame_id, step_mismatch

MAX_MEMORY_FRAMES = 32
"""Frames kept without a store (about 3.7 MB each at 640x480)."""


class LocalSimClient:
    service = "sim"

    def __init__(
        self, settings: SimSettings | None = None, store: Store | None = None, world: World | None = None
    ) -> None:
        self.world = world or World(settings or SimSettings())
        self.store = store
        self._states: dict[str, EpisodeState] = {}
        self._frames: OrderedDict[str, tuple[Observation, dict[str, Any]]] = OrderedDict()
        self._lock = threading.Lock()
        self._busy: dict[str, threading.Lock] = {}
        self._last: dict[str, EpisodeStep] = {}
        """The answer to each episode's last action (a replay of it answers the same)."""

    def state(self, episode_id: str) -> EpisodeState:
        """The episode's full simulator state (world frame: for tests and evaluation, not policies)."""
        return self._state(episode_id)

    def _state(self, episode_id: str) -> EpisodeState:
        state = self._states.get(episode_id)
        if state is None:
            raise ObjnavError(
                SimError.UNKNOWN_EPISODE, f"episode {episode_id!r} not found", episode_id=episode_id
            )
        return state

    def _frame(self, state: EpisodeState) -> str:
        obs = self.world.observe(state)
        meta = self.world.frame_meta(state, obs)
        fid = frame_id(state.episode_id, state.step)
        if self.store is not None:
            arrays = {"rgb": obs.rgb, "depth": obs.depth_m, "semantic": obs.semantic}
            return self.store.put_frame(fid, arrays, meta)
        key = keys.frame(fid)
        with self._lock:
            self._frames[key] = (obs, meta)
            while len(self._frames) > MAX_MEMORY_FRAMES:
                self._frames.popitem(last=False)
        return key

    def create_episode(
        self,
        scene: str,
        goal: str,
        episode_index: int = 0,
        episode_id: str | None = None,
        start_scene: ScenePose | None = None,
    ) -> EpisodeStep:
        request = CreateEpisodeRequest(
            scene=scene,
            goal=goal,
            episode_index=episode_index,
            episode_id=episode_id,
            start_scene=start_scene,
        )
        eid = keys.check_id(request.episode_id or f"ep-{uuid.uuid4().hex[:16]}", "episode id")
        with self._lock:
            if eid in self._states:
                raise ObjnavError(SimError.EPISODE_EXISTS, f"episode {eid!r} exists", episode_id=eid)
        start = agent_state_of(request.start_scene)
        state = self.world.new_episode(eid, request.scene, request.goal, request.episode_index, start=start)
        frame_key = self._frame(state)
        with self._lock:
            self._states[eid] = state
        return self.world.step_response(state, frame_key, None, False)

    def act(self, episode_id: str, action: Action, step: int | None = None) -> EpisodeStep:
        """Same as the service: one action at a time per episode (a concurrent one is EPISODE_BUSY);
        with ``step``, the last action replayed answers the same, another step is STEP_MISMATCH."""
        state = self._state(episode_id)
        with self._lock:
            busy = self._busy.setdefault(episode_id, threading.Lock())
        if not busy.acquire(blocking=False):
            raise ObjnavError(
                SimError.EPISODE_BUSY,
                f"episode {episode_id!r} is busy with another action",
                episode_id=episode_id,
            )
        try:
            state = self._state(episode_id)
            if step is not None and step != state.step:
                last = self._last.get(episode_id)
                if last is not None and step == state.step - 1 and last.action == Action(action):
                    return last
                raise step_mismatch(episode_id, step, state.step)
            new_state, collided = self.world.advance(state, Action(action))
            frame_key = self._frame(new_state)
            answer = self.world.step_response(new_state, frame_key, Action(action), collided)
            with self._lock:
                self._states[episode_id] = new_state
                self._last[episode_id] = answer
        finally:
            busy.release()
        return answer

    def episode(self, episode_id: str) -> EpisodeStep:
        state = self._state(episode_id)
        return self.world.step_response(state, keys.frame(frame_id(episode_id, state.step)), None, False)

    def metrics(self, episode_id: str) -> EpisodeMetrics:
        return self.world.metrics(self._state(episode_id))

    def topdown_png(self, episode_id: str) -> bytes:
        return encode_png(self.world.topdown(self._state(episode_id)))

    def scene(self, scene: str) -> SceneInfo:
        return self.world.scene_info(scene)

    def frame(self, frame_key: str) -> tuple[Observation, dict[str, Any]]:
        """An in-memory frame (only without a store)."""
        try:
            return self._frames[keys.frame(keys.frame_id_of(frame_key))]
        except KeyError:
            raise KeyNotFoundError(frame_key, "frame") from None

    def close(self) -> None:
        self.world.close()
