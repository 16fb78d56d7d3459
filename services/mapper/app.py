"""HTTP edge of the mapper service: validate, call the core, store, respond.

All state lives in Redis (see :mod:`services.mapper.state`), so any replica
can serve any episode. The routes run in FastAPI's thread pool (plain ``def``):
the cores are numpy and release the GIL for most of their work.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Annotated

from fastapi import APIRouter, Depends, FastAPI, Query, Request
from fastapi.responses import Response

from objnav.contracts.mapper import (
    MAP_VERSION_HEADER,
    DetectionsRequest,
    DetectionsResponse,
    ForgetObjectRequest,
    ForgetObjectResponse,
    FrontiersResponse,
    ObjectsResponse,
    ObservationRequest,
    ObservationResponse,
)
from objnav.encoding import ARRAY_MEDIA_TYPE, encode_array
from objnav.service.app import create_service_app
from objnav.service.deps import EpisodeIdPath, JsonBody
from services.mapper.operations import Mapper
from services.mapper.settings import MapperSettings
from services.mapper.state import RedisEpisodes


def get_mapper(request: Request) -> Mapper:
    mapper: Mapper = request.app.state.mapper
    return mapper


MapperDep = Annotated[Mapper, Depends(get_mapper)]

router = APIRouter(prefix="/v1/episodes/{episode_id}", tags=["mapper"])


@router.post("/observations", response_model=ObservationResponse, dependencies=[JsonBody])
def post_observation(
    episode_id: EpisodeIdPath, body: ObservationRequest, mapper: MapperDep
) -> ObservationResponse:
    """Integrate one observation (the frame's depth at ``pose``) into the episode's map."""
    return mapper.integrate(episode_id, body)


@router.get("/frontiers", response_model=FrontiersResponse)
def get_frontiers(
    episode_id: EpisodeIdPath,
    mapper: MapperDep,
    context: Annotated[bool, Query(description="Add views, regions and the regions' objects.")] = False,
    goal: Annotated[
        str | None, Query(min_length=1, max_length=64, description="Mark regions holding this category.")
    ] = None,
    beyond_range: Annotated[
        bool,
        Query(
            description="Instead: the nearest frontiers at least the frontier range (5 m) away, "
            "nearest first (where to go when none in range is left)."
        ),
    ] = False,
) -> FrontiersResponse:
    """The best frontiers around the agent's last pose, each with the frames that describe it."""
    return mapper.frontiers(episode_id, context=context, goal=goal, beyond_range=beyond_range)


@router.post("/detections", response_model=DetectionsResponse, dependencies=[JsonBody])
def post_detections(
    episode_id: EpisodeIdPath, body: DetectionsRequest, mapper: MapperDep
) -> DetectionsResponse:
    """Project detection boxes of a frame into the map (object cells per category)."""
    return mapper.add_detections(episode_id, body)


@router.get("/objects", response_model=ObjectsResponse)
def get_objects(
    episode_id: EpisodeIdPath,
    mapper: MapperDep,
    category: Annotated[str | None, Query(max_length=64)] = None,
    outline_of: Annotated[
        str | None, Query(max_length=64, description="This category's instances carry their outline cells.")
    ] = None,
) -> ObjectsResponse:
    """Seen object instances per category, nearest to the agent first."""
    return mapper.objects(episode_id, category, outline_of)


@router.post("/objects/forget", response_model=ForgetObjectResponse, dependencies=[JsonBody])
def post_forget_object(
    episode_id: EpisodeIdPath, body: ForgetObjectRequest, mapper: MapperDep
) -> ForgetObjectResponse:
    """Forget one localised instance (the group of ``category`` cells holding ``cell``)."""
    return mapper.forget_object(episode_id, body)


@router.get("/map", response_class=Response, responses={200: {"content": {ARRAY_MEDIA_TYPE: {}}}})
def get_map(episode_id: EpisodeIdPath, mapper: MapperDep) -> Response:
    """The map as an encoded (3, S, S) uint8 array: obstacle, explored, collision."""
    version, stacked = mapper.map_array(episode_id)
    return Response(
        encode_array(stacked), media_type=ARRAY_MEDIA_TYPE, headers={MAP_VERSION_HEADER: str(version)}
    )


@router.get("/map.png", response_class=Response, responses={200: {"content": {"image/png": {}}}})
def get_map_png(
    episode_id: EpisodeIdPath,
    mapper: MapperDep,
    request: Request,
    full: bool = False,
    scale: Annotated[int, Query(ge=1, le=4)] = 1,
) -> Response:
    """A picture: obstacles, explored area, frontiers by rank, the agent and its latest FOVs."""
    settings: MapperSettings = request.app.state.settings
    return Response(mapper.map_png(episode_id, settings.png_views, full, scale), media_type="image/png")


@router.delete("", status_code=204, response_class=Response)
def delete_episode(episode_id: EpisodeIdPath, mapper: MapperDep) -> Response:
    """Forget the episode's map, observations and objects."""
    mapper.delete(episode_id)
    return Response(status_code=204)


def create_app(settings: MapperSettings) -> FastAPI:
    @contextmanager
    def mapper_resource(app: FastAPI) -> Iterator[None]:
        store = app.state.store  # opened by the shared lifespan just before this
        episodes = RedisEpisodes(store, settings.update_attempts)
        app.state.mapper = Mapper(episodes, store, settings.mapper_config(), settings.update_attempts)
        yield

    return create_service_app(
        settings,
        title="objnav mapper",
        description=(
            "Layout map from depth observations, frontiers with their observations (the thesis's "
            "contextual representation) and goal localisation from detections."
        ),
        routers=[router],
        resources=mapper_resource,
        info=lambda app: {
            "map_size_cells": 960,
            "cell_size_m": 0.05,
            "local_size_cells": settings.local_size_cells,
        },
    )
