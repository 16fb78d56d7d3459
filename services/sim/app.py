"""HTTP edge of the simulator: validate, call the world, store state and frames in Redis, respond.

Episode state lives in Redis through :class:`services.sim.state.RedisEpisodes` (see there
for the keys, the compare-and-set and the per-episode lock); creating an episode and acting
in it are :func:`services.sim.state.create_episode` and :func:`~services.sim.state.act`, the
same functions the in-process client calls.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Annotated, Any

from fastapi import APIRouter, Depends, FastAPI, Path, Request
from fastapi.responses import Response

from objnav import keys
from objnav.contracts.common import ErrorResponse
from objnav.contracts.sim import (
    MAX_SCENE_ID_CHARS,
    SCENE_ID_PATTERN,
    ActionRequest,
    ConvertedEpisode,
    CreateEpisodeRequest,
    EpisodeMetrics,
    EpisodeStep,
    HabitatEpisodeRequest,
    SceneInfo,
    check_scene_id,
)
from objnav.map_picture import encode_png
from objnav.service.app import create_service_app
from objnav.service.deps import EpisodeIdPath, JsonBody, StoreDep
from objnav.store import Store
from services.sim import state as episodes
from services.sim.core.episode import EpisodeState
from services.sim.settings import SimSettings
from services.sim.state import LOCK_MARGIN_S, STATE_PART, RedisEpisodes
from services.sim.world import World, frame_id

if TYPE_CHECKING:
    from services.sim.gibson.episodes import HouseTasks

__all__ = ["STATE_PART", "create_app", "load_state"]

ERRORS: dict[int | str, dict[str, Any]] = {code: {"model": ErrorResponse} for code in (404, 409, 422, 503)}


def get_world(request: Request) -> World:
    world: World = request.app.state.world
    return world


WorldDep = Annotated[World, Depends(get_world)]
router = APIRouter(prefix="/v1", tags=["sim"], responses=ERRORS)


def _episodes(world: World, store: Store) -> RedisEpisodes:
    settings = world.settings
    lock_ttl_s = 2 * settings.render_timeout_s + LOCK_MARGIN_S  # covers a render and its retry
    return RedisEpisodes(store, lock_ttl_s, settings.frame_ttl_s)


def load_state(store: Store, episode_id: str) -> tuple[int, EpisodeState]:
    stored = RedisEpisodes(store, 0.0).load(episode_id)
    return stored.version, stored.state


@router.post("/episodes", response_model=EpisodeStep, status_code=201, dependencies=[JsonBody])
def create_episode(body: CreateEpisodeRequest, world: WorldDep, store: StoreDep) -> EpisodeStep:
    """Start an episode at ``start_scene`` if given (checked: on the navigable floor, the goal
    reachable), else at the deterministic start of (scene, goal, episode_index); renders step 0.
    A refused request stores nothing."""
    return episodes.create_episode(world, _episodes(world, store), body)


@router.get("/episodes/{episode_id}", response_model=EpisodeStep)
def get_episode(episode_id: EpisodeIdPath, world: WorldDep, store: StoreDep) -> EpisodeStep:
    """The episode's current step (pose, done, key of the latest frame)."""
    _, state = load_state(store, episode_id)
    return world.step_response(state, keys.frame(frame_id(episode_id, state.step)), None, False)


@router.post("/episodes/{episode_id}/actions", response_model=EpisodeStep, dependencies=[JsonBody])
def act(episode_id: EpisodeIdPath, body: ActionRequest, world: WorldDep, store: StoreDep) -> EpisodeStep:
    """Take one action, render, store the frame, then commit the new state (compare-and-set).

    With ``step``: a replay of the last action (its step and action) answers the same without
    acting again (a retry after a lost reply); another step is a 409 STEP_MISMATCH."""
    return episodes.act(world, _episodes(world, store), episode_id, body.action, body.step)


@router.get("/episodes/{episode_id}/metrics", response_model=EpisodeMetrics)
def metrics(episode_id: EpisodeIdPath, world: WorldDep, store: StoreDep) -> EpisodeMetrics:
    """SR/SPL/DTG terms of the episode so far (final once done)."""
    return world.metrics(load_state(store, episode_id)[1])


@router.get(
    "/episodes/{episode_id}/topdown.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
def topdown(episode_id: EpisodeIdPath, world: WorldDep, store: StoreDep) -> Response:
    """Rooms, objects (goal in red), the goal's view points, the path, the agent."""
    return Response(encode_png(world.topdown(load_state(store, episode_id)[1])), media_type="image/png")


@router.post("/habitat/episodes/convert", response_model=ConvertedEpisode, dependencies=[JsonBody])
def convert_habitat_episode(body: HabitatEpisodeRequest, request: Request) -> ConvertedEpisode:
    """One episode of a Habitat ObjectNav file in the scene frame, with this simulator's Gibson
    data (``OBJNAV_SIM_GIBSON_*``): callers never read house data themselves. An episode that
    cannot run is a 422 GIBSON_EPISODE_INVALID naming ``where``."""
    from services.sim.gibson.episodes import convert_habitat_episode as convert

    return convert(body.episode, _houses(request.app), body.where)


def _houses(app: FastAPI) -> HouseTasks:
    with app.state.houses_lock:
        if app.state.houses is None:
            from services.sim.gibson.episodes import HouseTasks

            app.state.houses = HouseTasks()
        houses: HouseTasks = app.state.houses
    return houses


@router.get("/scenes/{scene:path}", response_model=SceneInfo)
def scene_info(
    scene: Annotated[
        str, Path(pattern=SCENE_ID_PATTERN, max_length=MAX_SCENE_ID_CHARS, description="A scene id.")
    ],
    world: WorldDep,
) -> SceneInfo:
    """Rooms, objects and reachable goal categories of a scene (world frame)."""
    return world.scene_info(check_scene_id(scene))


def create_app(settings: SimSettings) -> FastAPI:
    @contextmanager
    def resources(app: FastAPI) -> Iterator[None]:
        app.state.world = World(settings)
        app.state.houses, app.state.houses_lock = None, threading.Lock()  # Gibson tasks, on first use
        try:
            yield
        finally:
            app.state.world.close()

    def info(app: FastAPI) -> dict[str, Any]:
        world: World | None = getattr(app.state, "world", None)
        return world.info() if world else {}

    return create_service_app(
        settings,
        title="objnav sim",
        description=(
            "Procedural houses rendered with pybullet: Habitat's ObjectNav sensors, actions and metrics."
        ),
        routers=[router],
        resources=resources,
        info=info,
    )
