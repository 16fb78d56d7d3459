"""HTTP client of the scorer service (same methods and types as services.scorer.local.LocalScorer)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from objnav.clients.base import ServiceClient
from objnav.contracts.scorer import (
    RESERVED_FORM_FIELDS,
    FrameInput,
    ScoreDescriptionsRequest,
    ScoreFramesResponse,
    ScoreFrontiersRequest,
    ScoreOptions,
    ScoreResponse,
    UploadedImage,
)


class ScorerClient(ServiceClient):
    service = "scorer"

    def score_descriptions(self, request: ScoreDescriptionsRequest) -> ScoreResponse:
        return self.post_model("/v1/score/descriptions", request, ScoreResponse)

    def score_frontiers(self, request: ScoreFrontiersRequest) -> ScoreResponse:
        return self.post_model("/v1/score/frontiers", request, ScoreResponse)

    def score_frames(
        self, options: ScoreOptions, groups: Mapping[str, Sequence[FrameInput]]
    ) -> ScoreFramesResponse:
        """Upload groups of images (or name stored frames by key); each group is described and scored."""
        data: dict[str, list[str]] = {"goal": [options.goal]}
        if options.mode:
            data["mode"] = [options.mode]
        if options.model:
            data["model"] = [options.model]
        if options.labels is not None:
            data["labels"] = list(options.labels) or [""]
        files: list[tuple[str, tuple[str, bytes, str]]] = []
        for group, frames in groups.items():
            if group in RESERVED_FORM_FIELDS:
                raise ValueError(f"group name {group!r} is reserved ({', '.join(RESERVED_FORM_FIELDS)})")
            for frame in frames:
                if isinstance(frame, UploadedImage):
                    files.append((group, (frame.name, frame.data, frame.content_type)))
                else:
                    data.setdefault(group, []).append(frame)
        response = self.request("POST", "/v1/score/frames", data=data, files=files or None)
        return ScoreFramesResponse.model_validate_json(response.content)
