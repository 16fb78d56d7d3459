"""In-process scorer: the same methods and return types as objnav.clients.scorer.ScorerClient.

No HTTP and no Redis: models load in the constructor, scores are cached in memory.
The orchestrator's fast path and the benchmarks' baseline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from objnav.contracts.scorer import (
    FrameInput,
    ScoreDescriptionsRequest,
    ScoreFramesResponse,
    ScoreFrontiersRequest,
    ScoreOptions,
    ScoreResponse,
)
from objnav.errors import UpstreamUnavailableError
from services.scorer import frames as frames_core
from services.scorer.cache import MemoryScoreCache
from services.scorer.engine import ScorerEngine
from services.scorer.frames import Detector
from services.scorer.models import Models
from services.scorer.settings import ScorerSettings


class LocalScorer:
    def __init__(self, settings: ScorerSettings, detector: Detector | None = None) -> None:
        """Load the models now; ``detector`` (e.g. a DetectorClient) is needed for frames only."""
        self.settings = settings
        self.models = Models(settings)
        self.models.load()
        self.engine = ScorerEngine(settings, self.models, MemoryScoreCache())
        self.detector = detector

    def _detector(self) -> Detector:
        if self.detector is None:
            raise UpstreamUnavailableError("detector", "this LocalScorer was built without a detector")
        return self.detector

    def score_descriptions(self, request: ScoreDescriptionsRequest) -> ScoreResponse:
        return self.engine.score_descriptions(request)

    def score_frontiers(self, request: ScoreFrontiersRequest) -> ScoreResponse:
        return frames_core.score_frontiers(self.engine, self._detector(), request)

    def score_frames(
        self, options: ScoreOptions, groups: Mapping[str, Sequence[FrameInput]]
    ) -> ScoreFramesResponse:
        return frames_core.score_frames(self.engine, self._detector(), options, groups)
