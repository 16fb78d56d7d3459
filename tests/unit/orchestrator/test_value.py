"""llm-value's frontier values and selection, with a scorer given as a table of goal probabilities."""

from __future__ import annotations

from collections.abc import Sequence

import pytest

from services.orchestrator.core.value import (
    UNIFORM,
    FrontierFacts,
    PlacedObject,
    RegionFacts,
    ScoreCache,
    ValueConfig,
    among_unseen_labels,
    frontier_values,
    select_by_value,
)

P_BED = {"bed": 0.80, "nightstand": 0.55, "sink": 0.04, "oven": 0.03, "couch": 0.20}
"""P(goal = bed | one object word): what a language model says, roughly."""


class TableScorer:
    def __init__(self) -> None:
        self.asked: list[tuple[str, ...]] = []

    def __call__(self, contexts: Sequence[tuple[str, ...]]) -> list[float]:
        self.asked += contexts
        return [max(P_BED.get(w, UNIFORM) for w in words) for words in contexts]


def frontier(
    fid: str,
    rank: int,
    utility: float = 20.0,
    region: int | None = None,
    views: Sequence[tuple[str, float]] = (),
    x_m: float = 0.0,
) -> FrontierFacts:
    return FrontierFacts(fid, rank, utility, x_m, 0.0, list(views), region)


FRAME_WORDS = {"f-bedroom": ("nightstand",), "f-kitchen": ("oven", "sink"), "f-empty": ()}


def values_of(
    frontiers: Sequence[FrontierFacts],
    regions: dict[int, RegionFacts] | None = None,
    objects: Sequence[PlacedObject] = (),
    config: ValueConfig | None = None,
    scorer: TableScorer | None = None,
):
    cache = ScoreCache(scorer or TableScorer())
    return frontier_values(frontiers, regions or {}, objects, FRAME_WORDS.__getitem__, cache, config)


def test_a_frontier_beside_a_bed_is_valued_above_one_beside_a_sink_for_the_goal_bed() -> None:
    near_sink = frontier("a", rank=0, utility=30.0, x_m=0.0)  # the better cost-utility
    near_bed = frontier("b", rank=1, utility=20.0, x_m=10.0)
    placed = [PlacedObject("sink", 0.5, 0.5), PlacedObject("bed", 11.0, -1.0)]
    values = values_of([near_sink, near_bed], objects=placed)
    assert values[1].value > values[0].value
    assert values[1].sources == {"map-objects": 0.80} and values[0].sources == {"map-objects": 0.04}
    assert select_by_value([near_sink, near_bed], values) == "b"


def test_the_room_a_frontier_opens_from_describes_it() -> None:
    regions = {1: RegionFacts(("oven", "sink"), 3, False), 2: RegionFacts(("nightstand",), 3, False)}
    kitchen, bedroom = frontier("k", 0, 25.0, region=1), frontier("b", 1, 20.0, region=2)
    values = values_of([kitchen, bedroom], regions)
    assert values[0].sources == {"region": 0.04} and values[1].sources == {"region": 0.55}
    assert select_by_value([kitchen, bedroom], values) == "b"


def test_the_value_map_reading_is_the_confidence_weighted_mean_of_the_views() -> None:
    seen = frontier("v", 0, views=[("f-bedroom", 0.75), ("f-empty", 0.25)])
    (value,) = values_of([seen])
    assert value.sources["views"] == pytest.approx(0.75 * 0.55 + 0.25 * UNIFORM)


def test_a_room_seen_well_without_the_goal_lowers_its_frontiers() -> None:
    config = ValueConfig()
    same = RegionFacts(("couch",), 0, False)
    fresh, explored = frontier("old", 0, 30.0, region=1), frontier("new", 1, 20.0, region=2)
    regions = {1: RegionFacts(same.objects, config.seen_observations, False), 2: same}
    values = values_of([fresh, explored], regions, config=config)
    assert values[0].value == values[1].value  # the same objects, the same language value
    assert values[0].discount == config.seen_discount and values[1].discount == 1.0
    assert values[0].priority < values[1].priority
    assert select_by_value([fresh, explored], values) == "new"
    # below the threshold of observations the room is not yet "seen well"
    regions[1] = RegionFacts(same.objects, config.seen_observations - 1, False)
    assert values_of([fresh, explored], regions)[0].discount == 1.0
    # a room holding the goal is never discounted (the agent goes to the goal anyway)
    regions[1] = RegionFacts(same.objects, config.seen_observations + 5, True)
    assert values_of([fresh, explored], regions)[0].discount == 1.0


def test_with_no_language_signal_the_choice_is_nearest_frontiers() -> None:
    offers = [frontier("x", 1, 20.0), frontier("y", 0, 40.0), frontier("z", 2, 10.0)]
    values = values_of(offers)
    assert all(v.value == UNIFORM and v.sources == {} for v in values)
    assert select_by_value(offers, values) == "y"  # the cost-utility best, rank 0


def test_the_exponent_trades_the_language_signal_against_cost_utility() -> None:
    big_kitchen = frontier("k", 0, 100.0, views=[("f-kitchen", 1.0)])
    small_bedroom = frontier("b", 1, 5.0, views=[("f-bedroom", 1.0)])
    offers = [big_kitchen, small_bedroom]
    # ratios 0.24 and 3.3: at exponent 1 the kitchen's 20x utility still wins (24 vs 16.5), at 2 the
    # bedroom does (5.8 vs 54)
    assert select_by_value(offers, values_of(offers, config=ValueConfig(exponent=1.0))) == "k"
    assert select_by_value(offers, values_of(offers, config=ValueConfig(exponent=2.0))) == "b"


def test_each_object_list_is_scored_once_per_episode() -> None:
    scorer = TableScorer()
    cache = ScoreCache(scorer)
    offers = [frontier("a", 0, views=[("f-bedroom", 0.5)]), frontier("b", 1, views=[("f-bedroom", 0.9)])]
    regions = {1: RegionFacts(("sink", "oven"), 1, False)}
    offers.append(frontier("c", 2, region=1, views=[("f-kitchen", 0.3)]))  # same words, another order
    for _ in range(3):
        frontier_values(offers, regions, [], FRAME_WORDS.__getitem__, cache)
    assert sorted(scorer.asked) == [("nightstand",), ("oven", "sink")]
    assert cache.asked == 2


def test_select_needs_an_offer() -> None:
    with pytest.raises(ValueError):
        select_by_value([], [])


COPYING = {"chair": 0.02, "couch": 0.45, "potted plant": 0.03, "bed": 0.02, "toilet": 0.03, "tv": 0.45}
"""The label softmax for "A room containing couch and tv": the labels it names take the mass."""


def test_a_contexts_goal_probability_is_read_among_the_labels_it_does_not_name() -> None:
    # 0.03 of the 0.10 left to the four unnamed labels: 0.3 among them, x 4/6 on the six-label scale
    assert among_unseen_labels(COPYING, "toilet", ["couch", "tv"]) == pytest.approx(0.2)
    assert among_unseen_labels(COPYING, "toilet", []) == pytest.approx(0.03)  # nothing named
    # words that are no label, and the goal named (a false detection), change nothing
    assert among_unseen_labels(COPYING, "toilet", ["couch", "tv", "sink", "toilet"]) == pytest.approx(0.2)


def test_naming_other_goal_categories_is_no_evidence_against_the_goal() -> None:
    # the unnamed labels equally likely: the prior of a context with no object, 1/6
    level = {"couch": 0.4, "tv": 0.4, "chair": 0.05, "potted plant": 0.05, "bed": 0.05, "toilet": 0.05}
    assert among_unseen_labels(level, "toilet", ["couch", "tv"]) == pytest.approx(UNIFORM)
    # the goal ahead of the other unnamed labels: above the prior (read over all six it was 0.08)
    leaning = {**level, "toilet": 0.08, "bed": 0.02}
    assert among_unseen_labels(leaning, "toilet", ["couch", "tv"]) == pytest.approx(0.08 / 0.20 * 4 / 6)
    assert among_unseen_labels(leaning, "toilet", ["couch", "tv"]) > UNIFORM > leaning["toilet"]
