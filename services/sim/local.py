"""The simulator in-process: the same methods and return types as :class:`objnav.clients.sim.SimClient`.

Episode state stays in memory. Frames go to a :class:`~objnav.store.Store` when one is
given (the same keys and meta the service writes, so the rest of the loop reads them
unchanged); without one they stay in memory (:meth:`LocalSimClient.frame`).
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

from objnav import keys
from objnav.contracts.common import Action
from objnav.contracts.sim import (
    ConvertedEpisode,
    CreateEpisodeRequest,
    EpisodeMetrics,
    EpisodeStep,
    SceneInfo,
    ScenePose,
)
from objnav.map_picture import encode_png
from objnav.store import Store
from services.sim.core.episode import EpisodeState
from services.sim.core.render import Observation
from services.sim.settings import SimSettings
from services.sim.state import MemoryEpisodes, act, create_episode
from services.sim.world import World, frame_id

if TYPE_CHECKING:  # the Gibson code loads only when a Habitat file is converted
    from services.sim.gibson.episodes import HouseTasks


class LocalSimClient:
    service = "sim"

    def __init__(
        self, settings: SimSettings | None = None, store: Store | None = None, world: World | None = None
    ) -> None:
        self.world = world or World(settings or SimSettings())
        self.store = store
        self.episodes = MemoryEpisodes(store)
        self._houses: HouseTasks | None = None
        self._houses_lock = threading.Lock()

    def state(self, episode_id: str) -> EpisodeState:
        """The episode's full simulator state (world frame: for tests and evaluation, not policies)."""
        return self._state(episode_id)

    def _state(self, episode_id: str) -> EpisodeState:
        return self.episodes.load(episode_id).state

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
        return create_episode(self.world, self.episodes, request)

    def act(self, episode_id: str, action: Action, step: int | None = None) -> EpisodeStep:
        """Same as the service: one action at a time per episode (a concurrent one is EPISODE_BUSY);
        with ``step``, the last action replayed answers the same, another step is STEP_MISMATCH."""
        return act(self.world, self.episodes, episode_id, Action(action), step)

    def episode(self, episode_id: str) -> EpisodeStep:
        state = self._state(episode_id)
        return self.world.step_response(state, keys.frame(frame_id(episode_id, state.step)), None, False)

    def metrics(self, episode_id: str) -> EpisodeMetrics:
        return self.world.metrics(self._state(episode_id))

    def topdown_png(self, episode_id: str) -> bytes:
        return encode_png(self.world.topdown(self._state(episode_id)))

    def scene(self, scene: str) -> SceneInfo:
        return self.world.scene_info(scene)

    def convert_habitat_episode(self, episode: Any, where: str = "episode") -> ConvertedEpisode:
        from services.sim.gibson.episodes import HouseTasks, convert_habitat_episode

        with self._houses_lock:
            if self._houses is None:
                self._houses = HouseTasks()  # the Gibson data of this simulator (OBJNAV_SIM_GIBSON_*)
        return convert_habitat_episode(episode, self._houses, where)

    def frame(self, frame_key: str) -> tuple[Observation, dict[str, Any]]:
        """An in-memory frame (only without a store)."""
        return self.episodes.frame(frame_key)

    def close(self) -> None:
        self.world.close()
