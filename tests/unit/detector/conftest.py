from __future__ import annotations

from pathlib import Path

import pytest

from tests.unit.detector.synthetic import trained_segment_weights, trained_weights


@pytest.fixture(scope="session")
def tiny_weights(request: pytest.FixtureRequest) -> Path:
    """YOLOv8n trained on the synthetic rectangles (cached across sessions by recipe)."""
    return trained_weights(Path(request.config.cache.mkdir("objnav-detector-tiny")))


@pytest.fixture(scope="session")
def tiny_segment_weights(request: pytest.FixtureRequest, tiny_weights: Path) -> Path:
    """YOLOv8n-seg started from :func:`tiny_weights` (box weights) and trained on synthetic
    ellipses with polygon labels (cached across sessions by recipe)."""
    return trained_segment_weights(Path(request.config.cache.mkdir("objnav-detector-tiny")), tiny_weights)
