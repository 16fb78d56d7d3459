"""HTTP client of the simulator service; :class:`services.sim.local.LocalSimClient` mirrors it."""

from __future__ import annotations

from typing import Any

from objnav.clients.base import ServiceClient
from objnav.contracts.common import Action
from objnav.contracts.sim import (
    ActionRequest,
    ConvertedEpisode,
    CreateEpisodeRequest,
    EpisodeMetrics,
    EpisodeStep,
    HabitatEpisodeRequest,
    SceneInfo,
    ScenePose,
)


class SimClient(ServiceClient):
    service = "sim"

    def create_episode(
        self,
        scene: str,
        goal: str,
        episode_index: int = 0,
        episode_id: str | None = None,
        start_scene: ScenePose | None = None,
    ) -> EpisodeStep:
        """``start_scene``: an explicit start (scene frame); default: drawn from the index."""
        body = CreateEpisodeRequest(
            scene=scene,
            goal=goal,
            episode_index=episode_index,
            episode_id=episode_id,
            start_scene=start_scene,
        )
        return self.post_model("/v1/episodes", body, EpisodeStep)

    def act(self, episode_id: str, action: Action, step: int | None = None) -> EpisodeStep:
        """One action; with ``step`` (the step the episode is at) a retry is idempotent."""
        return self.post_model(
            f"/v1/episodes/{episode_id}/actions", ActionRequest(action=action, step=step), EpisodeStep
        )

    def episode(self, episode_id: str) -> EpisodeStep:
        return self.get_model(f"/v1/episodes/{episode_id}", EpisodeStep)

    def metrics(self, episode_id: str) -> EpisodeMetrics:
        return self.get_model(f"/v1/episodes/{episode_id}/metrics", EpisodeMetrics)

    def topdown_png(self, episode_id: str) -> bytes:
        return self.request("GET", f"/v1/episodes/{episode_id}/topdown.png").content

    def scene(self, scene: str) -> SceneInfo:
        return self.get_model(f"/v1/scenes/{scene}", SceneInfo)

    def convert_habitat_episode(self, episode: Any, where: str = "episode") -> ConvertedEpisode:
        """One Habitat ObjectNav episode converted by the simulator into its scene frame."""
        body = HabitatEpisodeRequest(episode=episode, where=where)
        return self.post_model("/v1/habitat/episodes/convert", body, ConvertedEpisode)
