from __future__ import annotations

import pytest

from objnav.contracts.common import Detection
from services.scorer.core.descriptions import (
    ObjectOrder,
    describe,
    describe_words,
    normalise_word,
    object_phrase,
    room_sentence,
    sentence,
    sentence_parts,
)


def det(category: str, confidence: float = 0.95) -> Detection:
    return Detection(category=category, confidence=confidence, box_xyxy_px=(0, 0, 10, 10), source="test")


def test_raw_lists_counts_and_frequency_order() -> None:
    frames = [
        [det("chair", 0.91), det("dining table", 0.97), det("chair", 0.93)],
        [det("chair", 0.92), det("vase", 0.99)],
        [],
    ]
    d = describe(frames)
    assert d.per_frame == (("chair", "dining table", "chair"), ("chair", "vase"), ())
    assert d.names == ("chair", "vase", "dining table")  # chair in 2 frames; vase beats table on confidence
    chair = d.objects[0]
    assert (chair.frames, chair.detections, chair.max_confidence) == (2, 3, 0.93)
    assert d.context == "A room containing chair, vase, dining table, and"


def test_confidence_order_and_cap_keeps_the_first() -> None:
    frames = [[det("book", 0.5), det("tv", 0.99), det("clock", 0.7)], [det("book", 0.6)]]
    d = describe(frames, order=ObjectOrder.CONFIDENCE, max_objects=2)
    assert d.names == ("tv", "clock")
    assert d.dropped == ("book",)
    assert describe(frames, max_objects=2).names == ("book", "tv")


def test_min_confidence_and_exclude_and_normalisation() -> None:
    frames = [[det("Potted_Plant", 0.95), det("cup", 0.2), det("wall")]]
    d = describe(frames, min_confidence=0.5, exclude=["wall"])
    assert d.names == ("potted plant",)
    assert d.per_frame == (("potted plant",),)
    assert normalise_word("  Dining   TABLE ") == "dining table"


def test_empty_observations_give_an_empty_description() -> None:
    d = describe([[], []])
    assert d.empty and d.names == () and d.per_frame == ((), ())
    assert d.context == "A room containing"
    assert describe([]).empty


def test_thesis_template() -> None:
    assert sentence(["bed", "lamp", "chair"], "tv") == "A room containing bed, lamp, chair, and tv."
    assert sentence(["sink"], "toilet") == "A room containing sink and toilet."
    assert sentence([], "bed") == "A room containing bed."
    prefix, label = sentence_parts(["bed", "lamp"], "potted plant")
    assert prefix + label == sentence(["bed", "lamp"], "potted plant")
    assert label == " potted plant."


def test_object_phrase_and_room_sentence() -> None:
    assert object_phrase(["sink"]) == "sink"
    assert object_phrase(["sink", "towel"]) == "sink and towel"
    assert object_phrase(["sink", "towel", "cup"]) == "sink, towel, and cup"
    assert room_sentence(["sink", "towel"]) == "A room containing sink and towel."
    assert room_sentence([]) == "A room."


def test_words_repeat_counts_as_detections() -> None:
    d = describe_words(["sink", "towel", "sink"])
    assert d.names == ("sink", "towel")
    assert d.objects[0].detections == 2


def test_cap_must_be_positive() -> None:
    with pytest.raises(ValueError):
        describe([[det("bed")]], max_objects=0)
