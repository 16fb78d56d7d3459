"""HTTP edge of the simulator: validate, call the world, store state and frames in Redis, respond.

Episode state lives in Redis (``objnav:episode:{id}:sim``, a versioned hash with one JSON
field ``state``), so any replica serves any episode and a failed request changes nothing:
the new state is written last, by compare-and-set, after the frame is stored, all under a
short per-episode lock (``objnav:episode:{id}:sim-lock``) so concurrent requests cannot mix
one's frame with the other's state.
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from typing import Annotated, Any

import redis
from fastapi import APIRouter, Depends, FastAPI, Path, Request
from fastapi.responses import Response

from objnav import keys
from objnav.contracts.common import ErrorResponse
from objnav.contracts.sim import (
    MAX_SCENE_ID_CHARS,
    SCENE_ID_PATTERN,
    ActionRequest,
    CreateEpisodeRequest,
    EpisodeMetrics,
    EpisodeStep,
    SceneInfo,
    SimError,
    check_scene_id,
)
from objnav.errors import ObjnavError, StoreUnavailableError
from objnav.map_picture import encode_png
from objnav.service.app import create_service_app
from objnav.service.deps import EpisodeIdPath, JsonBody, StoreDep
from objnav.store import Store
from services.sim.core.episode import EpisodeState
from services.sim.settings import SimSettings
from services.sim.world import World, agent_state_of, frame_id, step_mismatch

STATE_PART = "sim"
STATE_FIELD = "state"
LAST_FIELD = "last"
"""The last action and whether it collided: a replay of it (same step id) answers the same."""
LOCK_PART = "sim-lock"
LOCK_MARGIN_S = 5.0
ERRORS: dict[int | str, dict[str, Any]] = {code: {"model": ErrorResponse} for code in (404, 409, 422, 503)}


def get_world(request: Request) -> World:
    world: World = request.app.state.world
    return world


WorldDep = Annotated[World, Depends(get_world)]
router = APIRouter(prefix="/v1", tags=["sim"], responses=ERRORS)


def _load(store: Store, episode_id: str) -> tuple[int, EpisodeState, dict[str, Any] | None]:
    current = store.get_versioned(keys.episode(episode_id, STATE_PART))
    if current.version == 0 or STATE_FIELD not in current.fields:
        raise ObjnavError(
            SimError.UNKNOWN_EPISODE,
            f"episode {episode_id!r} not found (unknown or expired)",
            episode_id=episode_id,
        )
    last = json.loads(current.fields[LAST_FIELD]) if LAST_FIELD in current.fields else None
    return current.version, EpisodeState.from_json(json.loads(current.fields[STATE_FIELD])), last


def load_state(store: Store, episode_id: str) -> tuple[int, EpisodeState]:
    version, state, _ = _load(store, episode_id)
    return version, state


def _save_state(
    store: Store, state: EpisodeState, expected_version: int, last: dict[str, Any] | None = None
) -> None:
    """The state and the last action's answer (``last``), in one compare-and-set."""
    key = keys.episode(state.episode_id, STATE_PART)
    fields = {STATE_FIELD: json.dumps(state.to_json()).encode()}
    if last is not None:
        fields[LAST_FIELD] = json.dumps(last).encode()
    store.put_versioned(key, expected_version, fields)


_RELEASE = "if redis.call('GET', KEYS[1]) == ARGV[1] then return redis.call('DEL', KEYS[1]) end return 0"


@contextmanager
def episode_lock(store: Store, episode_id: str, ttl_s: float) -> Iterator[None]:
    """One writer per episode: a second action (or a second create of the same id) meanwhile is a 409.

    The compare-and-set of the state alone would still let the loser overwrite the winner's frame
    (frames are keyed by episode and step), so the whole step runs under this short-lived lock."""
    key = keys.episode(episode_id, LOCK_PART)
    token = uuid.uuid4().hex
    try:
        acquired = store.redis.set(key, token, nx=True, px=int(ttl_s * 1000))
    except redis.RedisError as exc:
        raise StoreUnavailableError(str(exc) or type(exc).__name__) from None
    if not acquired:
        raise ObjnavError(
            SimError.EPISODE_BUSY,
            f"episode {episode_id!r} is busy with another request; retry (the lock expires by itself)",
            episode_id=episode_id,
        )
    try:
        yield
    finally:
        with suppress(redis.RedisError):  # expires by itself if Redis is gone
            store.redis.eval(_RELEASE, 1, key, token)


def _lock_ttl_s(world: World) -> float:
    return 2 * world.settings.render_timeout_s + LOCK_MARGIN_S


def _store_frame(world: World, store: Store, state: EpisodeState) -> str:
    if world.settings.frame_ttl_s is not None:
        store = Store(store.redis, world.settings.frame_ttl_s)  # a view with the frames' TTL
    obs = world.observe(state)
    arrays = {"rgb": obs.rgb, "depth": obs.depth_m, "semantic": obs.semantic}
    return store.put_frame(frame_id(state.episode_id, state.step), arrays, world.frame_meta(state, obs))


@router.post("/episodes", response_model=EpisodeStep, status_code=201, dependencies=[JsonBody])
def create_episode(body: CreateEpisodeRequest, world: WorldDep, store: StoreDep) -> EpisodeStep:
    """Start an episode at ``start_scene`` if given (checked: on the navigable floor, the goal
    reachable), else at the deterministic start of (scene, goal, episode_index); renders step 0.
    A refused request stores nothing."""
    episode_id = keys.check_id(body.episode_id or f"ep-{uuid.uuid4().hex[:16]}", "episode id")
    if store.get_versioned(keys.episode(episode_id, STATE_PART)).version != 0:
        raise ObjnavError(SimError.EPISODE_EXISTS, f"episode {episode_id!r} exists", episode_id=episode_id)
    start = agent_state_of(body.start_scene)
    state = world.new_episode(episode_id, body.scene, body.goal, body.episode_index, start=start)
    with episode_lock(store, episode_id, _lock_ttl_s(world)):
        if store.get_versioned(keys.episode(episode_id, STATE_PART)).version != 0:
            raise ObjnavError(
                SimError.EPISODE_EXISTS, f"episode {episode_id!r} exists", episode_id=episode_id
            )
        frame_key = _store_frame(world, store, state)
        _save_state(store, state, 0)
    return world.step_response(state, frame_key, None, False)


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
    with episode_lock(store, episode_id, _lock_ttl_s(world)):
        version, state, last = _load(store, episode_id)
        if body.step is not None and body.step != state.step:
            if last is not None and body.step == state.step - 1 and last["action"] == body.action.value:
                frame_key = keys.frame(frame_id(episode_id, state.step))
                return world.step_response(state, frame_key, body.action, bool(last["collided"]))
            raise step_mismatch(episode_id, body.step, state.step)
        new_state, collided = world.advance(state, body.action)
        frame_key = _store_frame(world, store, new_state)
        answer = {"action": body.action.value, "collided": collided}
        _save_state(store, new_state, version, answer)  # compare-and-set: a 409 if the lock had expired
    return world.step_response(new_state, frame_key, body.action, collided)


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
