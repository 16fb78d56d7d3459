"""The OpenAPI document of POST /v1/runs says what the run parser accepts (issue 20): the scenes
and goals patterns match exactly the texts that parse, and "scenes, episodes, or both" is there."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from objnav.contracts.orchestrator import GOALS_TEXT_PATTERN, SCENES_TEXT_PATTERN, RunRequest
from objnav.errors import ObjnavError
from services.orchestrator.evaluation import parse_goals, parse_scenes

PIECES = ["procgen:1", "procgen:12-14", "file:house_1.glb", "gibson:Allensville", "gibson:Allensville/1",
          "procgen:", "file:/etc/x", "gibson:1x", ",", " ", "  ,  ", "\t", "x", "-", ".."]
GOAL_PIECES = ["bed", "tv", "potted plant", "all", "chair", ",", " ", "beds", "Bed", "potted  plant"]


def parses(parse: object, text: str) -> bool:
    try:
        parse(text)  # type: ignore[operator]
    except ObjnavError as exc:
        return exc.code in {"BAD_RANGE", "RUN_TOO_LARGE"}  # well formed: refused for its size
    return True


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(PIECES), min_size=1, max_size=5))
def test_the_scenes_pattern_matches_exactly_what_parses(pieces: list[str]) -> None:
    text = "".join(pieces)
    assert bool(re.fullmatch(SCENES_TEXT_PATTERN, text)) == parses(parse_scenes, text), text


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(GOAL_PIECES), min_size=1, max_size=5))
def test_the_goals_pattern_matches_exactly_what_parses(pieces: list[str]) -> None:
    text = "".join(pieces)
    assert bool(re.fullmatch(GOALS_TEXT_PATTERN, text)) == parses(parse_goals, text), text


@pytest.mark.parametrize("field", ["scenes", "episodes"])
def test_scenes_or_episodes_is_in_the_schema(field: str) -> None:
    schema = RunRequest.model_json_schema()
    assert any(field in option["required"] for option in schema["anyOf"])
    assert schema["properties"]["scenes"]["pattern"] == SCENES_TEXT_PATTERN
