"""Exploration policies: how each method picks the next long-term goal while the goal is unseen.

Every policy shares the detector, mapper and planner; only exploration differs. Once
the goal category has been localised, the episode loop sends the planner to the nearest
seen instance whatever the policy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from objnav.contracts.common import Action, Detection
from objnav.contracts.mapper import Frontier, ObjectsResponse, Region
from objnav.contracts.orchestrator import Policy
from objnav.contracts.planner import Goal, GoalKind
from objnav.contracts.scorer import FrontierObjects, FrontierScore, ScoreDescriptionsRequest, ScoreResponse
from objnav.geometry import MapGeometry
from services.orchestrator.core.selection import ScoredFrontier, select_frontier, select_max_score
from services.orchestrator.core.value import (
    FrontierFacts,
    PlacedObject,
    RegionFacts,
    ScoreCache,
    ValueConfig,
    among_unseen_labels,
    frontier_values,
    select_by_value,
)

LOCAL_WINDOW_CELLS = 480
"""Random map samples are drawn in the thesis's 24 m local window around the agent."""
ITEM_RADIUS_M = 3.0
"""item-llm: objects localised within this distance of a frontier describe it."""
RANDOM_WALK_ACTIONS = (Action.MOVE_FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT)


@dataclass
class Choice:
    goal: Goal
    record: dict[str, Any]


@dataclass
class PolicyContext:
    goal_category: str
    step: int
    agent_cell: tuple[int, int]
    rng: np.random.Generator
    frames: Sequence[str]
    """Frame keys of the episode's observations so far (oldest first)."""
    detections: Mapping[str, Sequence[Detection]]
    """Detections per frame key."""
    score: Callable[[ScoreDescriptionsRequest], ScoreResponse]
    objects: Callable[[], ObjectsResponse]
    geometry: MapGeometry = field(default_factory=MapGeometry)
    regions: Mapping[int, Region] = field(default_factory=dict)
    """llm-value: the regions the offered frontiers open from (``frontiers?context=true``)."""
    score_cache: ScoreCache | None = None
    """llm-value: the episode's goal probabilities per object list (each context scored once)."""
    value_config: ValueConfig = field(default_factory=ValueConfig)


def frontier_goal(frontier: Frontier) -> Goal:
    return Goal(kind=GoalKind.FRONTIER, cells=[frontier.cell])


def random_point_goal(ctx: PolicyContext) -> Goal:
    half = LOCAL_WINDOW_CELLS // 2
    row0, col0 = ctx.agent_cell
    last = ctx.geometry.size_cells - 1
    row = int(np.clip(row0 + ctx.rng.integers(-half, half), 0, last))
    col = int(np.clip(col0 + ctx.rng.integers(-half, half), 0, last))
    return Goal(kind=GoalKind.POINT, cells=[(row, col)])


def _words(ctx: PolicyContext, frame_keys: Sequence[str]) -> list[str]:
    return [d.category for key in frame_keys for d in ctx.detections.get(key, ())]


def _describe_observations(ctx: PolicyContext, frontiers: Sequence[Frontier]) -> dict[str, list[str]]:
    return {f.id: _words(ctx, f.observation_keys) for f in frontiers}


def _describe_random_frames(ctx: PolicyContext, frontiers: Sequence[Frontier]) -> dict[str, list[str]]:
    described: dict[str, list[str]] = {}
    for frontier in frontiers:
        count = min(len(ctx.frames), max(1, len(frontier.observation_keys)))
        none = np.array([], np.int64)
        picks = ctx.rng.choice(len(ctx.frames), size=count, replace=False) if count else none
        described[frontier.id] = _words(ctx, [ctx.frames[int(i)] for i in picks])
    return described


def _describe_map_items(ctx: PolicyContext, frontiers: Sequence[Frontier]) -> dict[str, list[str]]:
    instances = [inst for group in ctx.objects().instances.values() for inst in group]
    return {
        f.id: [
            inst.category
            for inst in instances
            if math.hypot(inst.x_m - f.x_m, inst.y_m - f.y_m) <= ITEM_RADIUS_M
        ]
        for f in frontiers
    }


DESCRIBERS: dict[Policy, Callable[[PolicyContext, Sequence[Frontier]], dict[str, list[str]]]] = {
    Policy.LLM_FRONTIER: _describe_observations,
    Policy.LLM_MAX_SCORE: _describe_observations,
    Policy.RANDOM_RGB: _describe_random_frames,
    Policy.ITEM_LLM: _describe_map_items,
}


VALUE_POLICIES = (Policy.LLM_VALUE, Policy.LLM_VALUE_RANDOM_RGB)
"""Policies that ask the mapper for each frontier's views and region (``frontiers?context=true``)."""


def score_words_with(ctx: PolicyContext) -> Callable[[Sequence[tuple[str, ...]]], list[float]]:
    """The scorer asked for the goal probability of many object lists, ``max_batch`` per request
    (among the labels each list does not name, unless ``value_config.among_unseen_labels`` is off)."""

    def score(contexts: Sequence[tuple[str, ...]], max_batch: int = 32) -> list[float]:
        out: list[float] = []
        for start in range(0, len(contexts), max_batch):
            chunk = contexts[start : start + max_batch]
            request = ScoreDescriptionsRequest(
                goal=ctx.goal_category,
                frontiers=[FrontierObjects(id=f"c{i}", objects=list(w)) for i, w in enumerate(chunk)],
            )
            by_id = {s.id: _goal_value(ctx, s) for s in ctx.score(request).frontiers}
            out += [by_id[f"c{i}"] for i in range(len(chunk))]
        return out

    return score


def _goal_value(ctx: PolicyContext, scored: FrontierScore) -> float:
    if not ctx.value_config.among_unseen_labels:
        return scored.goal_probability
    named = [o.name for o in scored.description.objects]
    return among_unseen_labels(scored.distribution, ctx.goal_category, named)


def _random_words(ctx: PolicyContext) -> Callable[[], tuple[str, ...]]:
    def pick() -> tuple[str, ...]:
        if not ctx.frames:
            return ()
        return tuple(_words(ctx, [ctx.frames[int(ctx.rng.integers(len(ctx.frames)))]]))

    return pick


def choose_by_value(policy: Policy, ctx: PolicyContext, frontiers: Sequence[Frontier]) -> Choice:
    """llm-value (and its random-frames ablation): docs in :mod:`services.orchestrator.core.value`."""
    if ctx.score_cache is None:
        ctx.score_cache = ScoreCache(score_words_with(ctx))
    instances = [inst for group in ctx.objects().instances.values() for inst in group]
    placed = [PlacedObject(i.category, i.x_m, i.y_m) for i in instances]
    regions = {
        rid: RegionFacts(tuple(r.objects), r.observations, r.goal_seen) for rid, r in ctx.regions.items()
    }

    def own_words(key: str) -> tuple[str, ...]:
        return tuple(_words(ctx, [key]))

    frame_words: Callable[[str], tuple[str, ...]] = own_words
    if policy == Policy.LLM_VALUE_RANDOM_RGB:
        # Every context's words from random observations of the episode: each view's frame, each
        # room's list and each placed object's category (the first word of a random frame).
        pick = _random_words(ctx)
        frame_words = lambda _key: pick()  # noqa: E731
        regions = {rid: RegionFacts(pick(), r.observations, r.goal_seen) for rid, r in regions.items()}
        placed = [PlacedObject(w, i.x_m, i.y_m) for i in placed for w in pick()[:1]]
    facts = [
        FrontierFacts(
            f.id, f.rank, f.utility, f.x_m, f.y_m, [(v.frame_key, v.weight) for v in f.views], f.region_id
        )
        for f in frontiers
    ]
    values = frontier_values(facts, regions, placed, frame_words, ctx.score_cache, ctx.value_config)
    chosen = select_by_value(facts, values)
    offered = offered_rows(frontiers)
    for row, value, offer in zip(offered, values, frontiers, strict=True):
        row["score"] = round(value.value, 4)
        row["sources"] = {k: round(v, 4) for k, v in value.sources.items()}
        row["region"] = offer.region_id
        row["discount"] = value.discount
        row["priority"] = round(value.priority, 4)
        row["views"] = len(offer.views)
    by_id = {f.id: f for f in frontiers}
    return Choice(frontier_goal(by_id[chosen]), {"frontiers": offered, "chosen": chosen, "rule": "value"})


def offered_rows(frontiers: Sequence[Frontier]) -> list[dict[str, Any]]:
    return [
        {
            "id": f.id,
            "rank": f.rank,
            "utility": f.utility,
            "distance_m": round(f.distance_m, 3),
            "observations": len(f.observation_keys),
        }
        for f in frontiers
    ]


def choose_frontier(policy: Policy, ctx: PolicyContext, frontiers: Sequence[Frontier]) -> Choice:
    """Pick a frontier (non-empty list, best cost-utility first) the way ``policy`` does."""
    if policy in VALUE_POLICIES:
        return choose_by_value(policy, ctx, frontiers)
    offered = offered_rows(frontiers)
    by_id = {f.id: f for f in frontiers}
    if policy == Policy.NEAREST_FRONTIER:
        best = min(frontiers, key=lambda f: f.rank)
        return Choice(frontier_goal(best), {"frontiers": offered, "chosen": best.id, "rule": "utility"})
    described = DESCRIBERS[policy](ctx, frontiers)
    scores: dict[str, float] = {}
    contexts: dict[str, str] = {}
    non_empty = [FrontierObjects(id=fid, objects=words) for fid, words in described.items() if words]
    if non_empty:
        response = ctx.score(ScoreDescriptionsRequest(goal=ctx.goal_category, frontiers=non_empty))
        for scored in response.frontiers:
            if not scored.empty:
                scores[scored.id] = scored.goal_probability
            contexts[scored.id] = scored.description.context
    candidates = [ScoredFrontier(f.id, f.utility, scores.get(f.id)) for f in frontiers]
    select = select_max_score if policy == Policy.LLM_MAX_SCORE else select_frontier
    selection = select(candidates)
    for row in offered:
        row["objects"] = sorted(set(described.get(str(row["id"]), [])))
        row["score"] = scores.get(str(row["id"]))
        row["context"] = contexts.get(str(row["id"]))
    record = {"frontiers": offered, "chosen": selection.frontier_id, "rule": selection.rule}
    return Choice(frontier_goal(by_id[selection.frontier_id]), record)


def random_action(rng: np.random.Generator) -> Action:
    return RANDOM_WALK_ACTIONS[int(rng.integers(len(RANDOM_WALK_ACTIONS)))]
