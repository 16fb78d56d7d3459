"""``/v1/agents``: the robot step API (sessions in :mod:`services.orchestrator.agents`)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request, Response
from fastapi.concurrency import run_in_threadpool
from pydantic import ValidationError
from starlette.datastructures import UploadFile
from starlette.formparsers import MultiPartException

from objnav.contracts.agents import AGENT_STEP_PARTS, AgentError, AgentInfo, AgentRequest, AgentStepMeta
from objnav.contracts.agents import AgentStepResponse as StepResponse
from objnav.contracts.common import ErrorResponse
from objnav.contracts.frames import Channel
from objnav.contracts.orchestrator import DetectorKind
from objnav.errors import InvalidValueError, ObjnavError
from objnav.service.deps import JsonBody, StoreDep, require_media_type
from services.orchestrator.agents import AgentSessions
from services.orchestrator.robot_frames import check_frame, decode_part

router = APIRouter(prefix="/v1/agents", tags=["agents"])
_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorResponse} for code in (400, 404, 409, 413, 415, 422, 429, 503)
}
MultipartBody = require_media_type("multipart/form-data")


def get_sessions(request: Request) -> AgentSessions:
    sessions: AgentSessions = request.app.state.agents
    return sessions


SessionsDep = Annotated[AgentSessions, Depends(get_sessions)]


@router.post("", response_model=AgentInfo, status_code=201, dependencies=[JsonBody], responses=_ERRORS)
def open_agent(body: AgentRequest, sessions: SessionsDep) -> AgentInfo:
    """Open a session: the goal, the robot's camera, the policy and the detector."""
    return sessions.open(body)


@router.get("/{agent_id}", response_model=AgentInfo, responses=_ERRORS)
def get_agent(agent_id: str, sessions: SessionsDep) -> AgentInfo:
    return sessions.get(agent_id).info()


@router.delete("/{agent_id}", status_code=204, responses=_ERRORS)
def close_agent(agent_id: str, sessions: SessionsDep) -> Response:
    sessions.close(agent_id)
    return Response(status_code=204)


async def _parts(request: Request) -> dict[str, tuple[str, bytes]]:
    """The step body's parts as (media type, bytes); unknown or missing parts are refused."""
    limit = request.app.state.settings.max_body_bytes
    try:
        form = await request.form(
            max_files=len(AGENT_STEP_PARTS), max_fields=len(AGENT_STEP_PARTS), max_part_size=limit
        )
    except MultiPartException as exc:
        raise ObjnavError(AgentError.BAD_STEP_BODY, f"unreadable multipart body: {exc.message}") from None
    parts: dict[str, tuple[str, bytes]] = {}
    try:
        for name, value in form.multi_items():
            if name not in AGENT_STEP_PARTS or name in parts:
                raise ObjnavError(
                    AgentError.BAD_STEP_BODY,
                    f"unexpected or repeated part {name!r}; parts are {', '.join(AGENT_STEP_PARTS)}",
                    part=name,
                )
            if isinstance(value, UploadFile):
                kind = (value.content_type or "").split(";")[0].strip().lower()
                parts[name] = (kind, await value.read())
            else:
                parts[name] = ("application/json", value.encode())
    finally:
        await form.close()
    return parts


def _meta(raw: bytes) -> AgentStepMeta:
    try:
        return AgentStepMeta.model_validate_json(raw)
    except ValidationError as exc:
        raise InvalidValueError(exc) from None


@router.post(
    "/{agent_id}/steps", response_model=StepResponse, dependencies=[MultipartBody], responses=_ERRORS
)
async def step_agent(agent_id: str, request: Request, sessions: SessionsDep, store: StoreDep) -> StepResponse:
    """One step: the robot's frame and pose in, the next action and the agent's state out.

    Parts: ``meta`` (JSON: step, pose, collided), ``rgb`` and ``depth`` (encoded arrays or PNG),
    ``semantic`` with the ground-truth detector. A refused step changes nothing; sending the
    last answered step again returns the same answer."""
    session = sessions.get(agent_id)  # 404 before reading a large body
    parts = await _parts(request)
    needed = ["meta", Channel.RGB.value, Channel.DEPTH.value]
    if session.request.detector == DetectorKind.GROUND_TRUTH:
        needed.append(Channel.SEMANTIC.value)
    missing = [name for name in needed if name not in parts]
    if missing:
        raise ObjnavError(
            AgentError.BAD_STEP_BODY, f"the step lacks part(s) {', '.join(missing)}", missing=missing
        )
    meta = _meta(parts["meta"][1])
    channels = [Channel(name) for name in needed[1:]]
    arrays = check_frame(
        {c: decode_part(c, parts[c.value][0], parts[c.value][1]) for c in channels}, session.request.camera
    )
    return await run_in_threadpool(sessions.step, agent_id, meta, arrays, store.put_frame)
