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
from objnav.contracts.mapper import Frontier, ObjectsResponse
from objnav.contracts.orchestrator import Policy
from objnav.contracts.planner import Goal, GoalKind
from objnav.contracts.scorer import FrontierObjects, ScoreDescriptionsRequest, ScoreResponse
from objnav.geometry import MapGeometry
from services.orchestrator.core.selection import ScoredFrontier, select_frontier, select_max_score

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


def choose_frontier(policy: Policy, ctx: PolicyContext, frontiers: Sequence[Frontier]) -> Choice:
    """Pick a frontier (non-empty list, best cost-utility first) the way ``policy`` does."""
    offered = [
        {
            "id": f.id,
            "rank": f.rank,
            "utility": f.utility,
            "distance_m": round(f.distance_m, 3),
            "observations": len(f.observation_keys),
        }
        for f in frontiers
    ]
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
