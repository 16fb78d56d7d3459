"""Frames to scores: ask the detector for each frame's detections, then describe and score.

Shared by the HTTP app and the in-process client; the detector is anything with
the :class:`~objnav.clients.detector.DetectorClient` methods (the HTTP client, or an
in-process detector with the same methods).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

from objnav import keys
from objnav.contracts.detector import DetectResponse
from objnav.contracts.scorer import (
    FrameDetections,
    FrameInput,
    GroupScore,
    ScoreFramesResponse,
    ScoreFrontiersRequest,
    ScoreOptions,
    ScorerError,
    ScoreResponse,
    UploadedImage,
)
from objnav.errors import ObjnavError, UpstreamUnavailableError
from services.scorer.engine import FrontierInput, ScorerEngine

IMAGE_MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG\r\n\x1a\n", "image/png"),
    (b"\xff\xd8\xff", "image/jpeg"),
)
"""What the detector decodes: PNG and JPEG."""


class Detector(Protocol):
    def detect_batch(self, frame_keys: list[str]) -> list[DetectResponse]: ...

    def detect_image(self, image: bytes, content_type: str = "image/png") -> DetectResponse: ...


def sniff_image(data: bytes) -> str | None:
    """The image media type from the first bytes, or None when it is not a known image format."""
    return next((kind for magic, kind in IMAGE_MAGIC if data.startswith(magic)), None)


def check_upload(engine: ScorerEngine, image: UploadedImage) -> str:
    limit = engine.settings.max_file_bytes
    if len(image.data) > limit:
        raise ObjnavError(
            ScorerError.FILE_TOO_LARGE,
            f"{image.name}: {len(image.data)} bytes exceed the limit of {limit}",
            file=image.name,
            limit_bytes=limit,
        )
    kind = sniff_image(image.data)
    if kind is None:
        raise ObjnavError(
            ScorerError.NOT_AN_IMAGE,
            f"{image.name}: not a PNG or JPEG image",
            file=image.name,
        )
    return kind


def _detector_call(what: str, call: object) -> object:
    try:
        return call()  # type: ignore[operator]
    except ObjnavError as exc:
        if exc.status >= 500:  # the detector's own 5xx: say it is the detector
            raise UpstreamUnavailableError("detector", f"{what}: {exc.code}: {exc.message}") from None
        raise


def detect_keys(
    detector: Detector, frame_keys: Sequence[str], batch_size: int = 32
) -> dict[str, DetectResponse]:
    """Detections of each distinct frame key, in detector batch calls of at most ``batch_size`` keys."""
    unique = list(dict.fromkeys(frame_keys))
    found: dict[str, DetectResponse] = {}
    for start in range(0, len(unique), batch_size):
        chunk = unique[start : start + batch_size]
        results = _detector_call("detect_batch", lambda c=chunk: detector.detect_batch(c))
        assert isinstance(results, list)
        if len(results) != len(chunk):
            raise UpstreamUnavailableError(
                "detector", f"answered {len(results)} results for {len(chunk)} frames"
            )
        found.update(zip(chunk, results, strict=True))
    return found


def _check_frame_count(engine: ScorerEngine, count: int) -> None:
    if count > engine.settings.max_frames_per_frontier:
        raise ObjnavError(
            ScorerError.TOO_MANY_FRAMES,
            f"{count} frames exceed the limit of {engine.settings.max_frames_per_frontier}",
            limit=engine.settings.max_frames_per_frontier,
        )


def _check_keys(engine: ScorerEngine, frame_keys: Sequence[str]) -> list[str]:
    """Full frame keys (ids accepted); a malformed one is a 422."""
    _check_frame_count(engine, len(frame_keys))
    return [keys.frame(keys.frame_id_of(k)) for k in frame_keys]


def score_frontiers(
    engine: ScorerEngine, detector: Detector, request: ScoreFrontiersRequest
) -> ScoreResponse:
    """Frontiers with observation frame keys (what the orchestrator sends)."""
    engine.check_frontier_count(len(request.frontiers))
    engine.check_ids([f.id for f in request.frontiers])
    frontier_keys = [_check_keys(engine, f.frame_keys) for f in request.frontiers]
    resolved = engine.resolve(request)
    detected = detect_keys(
        detector, [k for ks in frontier_keys for k in ks], engine.settings.detector_batch_size
    )
    inputs = [
        FrontierInput(id=f.id, frames=[detected[k].detections for k in ks])
        for f, ks in zip(request.frontiers, frontier_keys, strict=True)
    ]
    return engine.response(resolved, engine.score_detections(resolved, inputs))


def score_frames(
    engine: ScorerEngine,
    detector: Detector,
    options: ScoreOptions,
    groups: Mapping[str, Sequence[FrameInput]],
) -> ScoreFramesResponse:
    """Offline analysis: groups of uploaded images or frame keys -> detections, description, scores."""
    engine.check_frontier_count(len(groups))
    total_files = sum(isinstance(f, UploadedImage) for frames in groups.values() for f in frames)
    if total_files > engine.settings.max_files:
        raise ObjnavError(
            ScorerError.TOO_MANY_FILES,
            f"{total_files} files exceed the limit of {engine.settings.max_files}",
            limit=engine.settings.max_files,
        )
    checked: dict[str, list[FrameInput]] = {}
    for name, frames in groups.items():
        if not frames:
            raise ObjnavError(ScorerError.BAD_UPLOAD, f"group {name!r} has no frames", group=name)
        _check_frame_count(engine, len(frames))
        checked[name] = [
            UploadedImage(f.name, f.data, check_upload(engine, f))
            if isinstance(f, UploadedImage)
            else keys.frame(keys.frame_id_of(f))
            for f in frames
        ]
    resolved = engine.resolve(options)
    by_key = detect_keys(
        detector,
        [f for frames in checked.values() for f in frames if isinstance(f, str)],
        engine.settings.detector_batch_size,
    )
    detected: dict[str, list[tuple[str, DetectResponse]]] = {}
    for name, frames in checked.items():
        detected[name] = []
        for f in frames:
            if isinstance(f, str):
                detected[name].append((f, by_key[f]))
            else:
                image = f
                result = _detector_call(
                    image.name, lambda image=image: detector.detect_image(image.data, image.content_type)
                )
                assert isinstance(result, DetectResponse)
                detected[name].append((image.name, result))
    inputs = [FrontierInput(id=name, frames=[r.detections for _, r in rs]) for name, rs in detected.items()]
    scores = engine.score_detections(resolved, inputs)
    detector_models = {r.model for rs in detected.values() for _, r in rs}
    return ScoreFramesResponse(
        goal=resolved.goal,
        mode=resolved.mode,
        model=resolved.model,
        labels=list(resolved.labels),
        detector_model=", ".join(sorted(detector_models)) or None,
        groups=[
            GroupScore(
                group=name,
                frames=[
                    FrameDetections(
                        name=n,
                        detections=r.detections,
                        image_width_px=r.image_width_px,
                        image_height_px=r.image_height_px,
                        cached=r.cached,
                    )
                    for n, r in rs
                ],
                score=score,
            )
            for (name, rs), score in zip(detected.items(), scores, strict=True)
        ],
    )
