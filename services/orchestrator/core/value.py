"""llm-value: a semantic value for every frontier, and a selection that trades it against cost-utility.

Three contexts describe a frontier, each scored once by the language model against the goal:

* ``views``: the value map. Every observation's objects are scored once (a frame with no
  object has the label-uniform value 1/6) and the value is spread over the cells its field of
  view covers, weighted by how near the view's centre line a cell lies (VLFM's confidence).
  A frontier reads the weighted average over the views that cover its cells; the mapper
  returns those views and weights (``GET frontiers?context=true``), so no grid is kept here.
* ``region``: the objects localised in the explored room the frontier opens from.
* ``map-objects``: the objects localised within a 4 m box around the frontier (L3MVN).

The frontier's value is the mean of the contexts it has (``prior``, 1/6, when it has none).
A context's goal probability is read among the labels it does not name
(:func:`among_unseen_labels`): the scorer's softmax over the six labels gives most of its mass to
labels the sentence names (a room "containing couch and tv" is scored as a couch or tv room), so
without this a frontier seen beside other goal categories looked less likely to lead to the goal.
Negative evidence: a room observed from inside at least ``seen_observations`` times, in which
the goal was not found, discounts the frontiers that open from it. Selection: the highest
``ratio ** exponent x discount x utility``, where ``ratio`` is the value over 1/6 and utility is
the thesis's cost-utility (chain size + 8 within 3 m): with no language signal (every ratio 1)
it is exactly nearest-frontier's choice.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from objnav.contracts.common import GOAL_CATEGORIES

UNIFORM = 1.0 / len(GOAL_CATEGORIES)
"""The goal probability of a context with no evidence (the scorer's six labels)."""

Words = tuple[str, ...]
ScoreWords = Callable[[Sequence[Words]], list[float]]
"""Goal probability of each (non-empty) object list, in order."""


@dataclass(frozen=True)
class ValueConfig:
    """The method's constants (docs/orchestrator.md says which houses chose each)."""

    box_half_m: float = 2.0
    """map-objects: instances whose centre lies within this of the frontier's cell, per axis."""
    seen_observations: int = 12
    """A region observed from inside this many times (a full turn is 12) counts as seen well."""
    seen_discount: float = 0.5
    """Factor on the priority of a frontier opening from a room seen well without the goal."""
    exponent: float = 1.0
    """Weight of the language signal against cost-utility."""
    min_ratio: float = 0.1
    """Ratios are clipped to [min_ratio, 1 / UNIFORM] (a zero would veto a frontier)."""
    among_unseen_labels: bool = True
    """Read each context's goal probability among the labels it does not name (False: the
    scorer's ``goal_probability`` over all six, as the first pilot did)."""


@dataclass(frozen=True)
class FrontierFacts:
    """What the mapper says about one offered frontier."""

    id: str
    rank: int
    utility: float
    x_m: float
    y_m: float
    views: Sequence[tuple[str, float]]
    """(frame key, weight) of the views that cover it."""
    region_id: int | None


@dataclass(frozen=True)
class RegionFacts:
    objects: Words
    observations: int
    goal_seen: bool


@dataclass(frozen=True)
class PlacedObject:
    category: str
    x_m: float
    y_m: float


@dataclass(frozen=True)
class FrontierValue:
    frontier_id: str
    value: float
    """Goal probability: the mean over ``sources``."""
    sources: dict[str, float]
    """Each context's goal probability (empty: ``value`` is the prior)."""
    discount: float
    priority: float


@dataclass
class ScoreCache:
    """Goal probabilities already asked for, keyed by the sorted object words: each context once."""

    score: ScoreWords
    known: dict[Words, float] = field(default_factory=dict)
    asked: int = 0

    def probabilities(self, contexts: Sequence[Words]) -> dict[Words, float]:
        keys = {tuple(sorted(words)) for words in contexts if words}
        missing = sorted(keys - self.known.keys())
        if missing:
            self.asked += len(missing)
            self.known.update(zip(missing, self.score(missing), strict=True))
        return {words: self.known[tuple(sorted(words))] for words in contexts if words}


def among_unseen_labels(distribution: Mapping[str, float], goal: str, named: Sequence[str]) -> float:
    """The goal's probability among the labels the context does not name (the goal always counts),
    on the scale of the full label set: ``P(goal) / P(unnamed labels) x unnamed / labels``. A
    context that says nothing about the goal beyond its named labels gets ``1 / labels`` (1/6),
    the prior of a context with no object, whatever it names."""
    named_set = set(named) - {goal}
    unnamed = [label for label in distribution if label not in named_set]
    mass = sum(distribution[label] for label in unnamed)
    p_goal = distribution.get(goal, 0.0)
    if mass <= 0.0 or goal not in distribution:
        return p_goal
    return p_goal / mass * len(unnamed) / len(distribution)


def box_words(frontier: FrontierFacts, objects: Sequence[PlacedObject], half_m: float) -> Words:
    return tuple(
        o.category
        for o in objects
        if abs(o.x_m - frontier.x_m) <= half_m and abs(o.y_m - frontier.y_m) <= half_m
    )


def frontier_values(
    frontiers: Sequence[FrontierFacts],
    regions: Mapping[int, RegionFacts],
    objects: Sequence[PlacedObject],
    frame_words: Callable[[str], Words],
    cache: ScoreCache,
    config: ValueConfig | None = None,
) -> list[FrontierValue]:
    """Value and priority of each frontier (same order); ``frame_words`` gives a frame's objects."""
    config = config or ValueConfig()
    contexts: list[_Contexts] = []
    wanted: list[Words] = []
    for frontier in frontiers:
        ctx = _Contexts(
            views=[(frame_words(key), weight) for key, weight in frontier.views if weight > 0],
            region=regions.get(frontier.region_id) if frontier.region_id is not None else None,
            box=box_words(frontier, objects, config.box_half_m),
        )
        contexts.append(ctx)
        wanted += [words for words, _ in ctx.views] + [ctx.box] + ([ctx.region.objects] if ctx.region else [])
    known = cache.probabilities(wanted)
    out = []
    for frontier, ctx in zip(frontiers, contexts, strict=True):
        sources = ctx.sources(known)
        value = mean_of_contexts(sources)
        seen_without_goal = (
            ctx.region is not None
            and ctx.region.observations >= config.seen_observations
            and not ctx.region.goal_seen
        )
        discount = config.seen_discount if seen_without_goal else 1.0
        out.append(
            FrontierValue(
                frontier.id, value, sources, discount, priority(value, discount, frontier.utility, config)
            )
        )
    return out


def mean_of_contexts(sources: Mapping[str, float]) -> float:
    """A frontier's value: the mean of its contexts' goal probabilities (none: the prior 1/6)."""
    return sum(sources.values()) / len(sources) if sources else UNIFORM


def priority(value: float, discount: float, utility: float, config: ValueConfig) -> float:
    """What the selection maximises: ``ratio ** exponent x discount x utility``."""
    ratio = min(max(value / UNIFORM, config.min_ratio), 1.0 / UNIFORM)
    return float(ratio**config.exponent * discount * utility)


@dataclass(frozen=True)
class _Contexts:
    views: list[tuple[Words, float]]
    region: RegionFacts | None
    box: Words

    def sources(self, known: Mapping[Words, float]) -> dict[str, float]:
        sources: dict[str, float] = {}
        total = sum(weight for _, weight in self.views)
        if total > 0:
            sources["views"] = sum(known.get(w, UNIFORM) * weight for w, weight in self.views) / total
        if self.region is not None and self.region.objects:
            sources["region"] = known[self.region.objects]
        if self.box:
            sources["map-objects"] = known[self.box]
        return sources


def select_by_value(frontiers: Sequence[FrontierFacts], values: Sequence[FrontierValue]) -> str:
    """The highest priority (ties: the better cost-utility rank)."""
    if not frontiers:
        raise ValueError("no frontier to select from")
    ranked = sorted(zip(frontiers, values, strict=True), key=lambda fv: (-fv[1].priority, fv[0].rank))
    return ranked[0][0].id
