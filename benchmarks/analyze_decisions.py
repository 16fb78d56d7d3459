"""Were the frontiers each policy chose the ones that lead to the goal? (decision-level analysis)

Reads the episodes of an ``objnav eval`` output folder (``episodes/*/trajectory.json``) and, for
every recorded frontier decision, measures with the simulator's ground truth how far each offered
frontier is from the goal: the geodesic distance from the frontier's cell (agent map -> episode
frame -> scene frame) to the goal's view points, on the scene's true navigation grid. Then, over
the decisions that offered at least two frontiers at different distances from the goal, it reports
for each *selection rule* applied to the same offers and scores:

- ``oracle``: how often the rule's pick is the frontier nearest the goal,
- ``regret``: mean extra geodesic metres from the pick to the goal over the best offer,
- and, for the scores themselves, the pairwise AUC: P(score of the frontier nearer the goal >
  score of the farther one), over scored pairs (0.5 = no signal).

The rules are re-applied to the recorded offers, so the comparison is counterfactual per decision
(what each rule would have picked *here*), not per episode: later decisions would differ.

    .venv/bin/python benchmarks/analyze_decisions.py runs/val12-yolo [--policy llm-frontier]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import re
import statistics
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from objnav.contracts.common import AGENT_HEIGHT_M, AGENT_RADIUS_M  # noqa: E402
from objnav.contracts.sim import ScenePose  # noqa: E402
from objnav.geometry import MapGeometry  # noqa: E402
from services.orchestrator.core.selection import ScoredFrontier, order_by_utility, select_frontier  # noqa: E402
from services.orchestrator.core.value import UNIFORM, ValueConfig, mean_of_contexts, priority  # noqa: E402
from services.sim.core import episode as ep  # noqa: E402
from services.sim.core.geodesic import below_sight, goal_field  # noqa: E402
from services.sim.core.navgrid import build_navgrid  # noqa: E402
from services.sim.settings import SimSettings  # noqa: E402
from services.sim.world import load_scene  # noqa: E402

CELL_ID = re.compile(r"^r(\d+)c(\d+)$")
NEAR_CELLS = 6  # a frontier cell on a wall's edge: take the best navigable cell this close


class GoalTruth:
    """One (scene, goal, episode index, view-point rule): its true geodesic field and the episode's start.

    ``current``: the simulator's view points of today (the success radius is measured over
    furniture lower than the camera); otherwise the rule of older runs (every object a wall).
    ``start``: the start a result recorded (``start_scene``); None: drawn again from the index.
    """

    def __init__(
        self,
        scene_id: str,
        goal: str,
        index: int,
        settings: SimSettings,
        current: bool = True,
        start: dict[str, float] | None = None,
    ) -> None:
        scene = load_scene(scene_id, settings.scene_dir)
        nav = (
            scene.task.navgrid
            if scene.task is not None
            else build_navgrid(scene, AGENT_RADIUS_M, AGENT_HEIGHT_M)
        )
        instances = scene.instances_of(goal)
        if scene.task is not None:
            _, field_m = scene.task.goal_field(goal, instances)
        else:
            see_over = below_sight(scene.objects, AGENT_HEIGHT_M) if current else None
            _, field_m = goal_field(nav, instances, see_over)
        if start is not None:
            drawn = ScenePose(**start)
        elif scene.task is not None:
            drawn = scene.task.sample_start(nav, field_m, scene_id, goal, index)
        else:
            drawn = ep.sample_start(
                nav,
                field_m,
                scene_id,
                goal,
                index,
                settings.min_start_distance_m,
                settings.max_start_distance_m,
            )
        self.scene, self.nav, self.field_m, self.start = scene, nav, field_m, drawn
        self.geodesic_start_m = ep.distance_at(field_m, nav.frame, drawn.x_m, drawn.y_m)

    def distance_of_cell(self, row: int, col: int, geometry: MapGeometry) -> float:
        """Geodesic metres from an agent-map cell to the goal (inf when unreachable)."""
        x_e, y_e = geometry.xy_of(row, col)
        c, s = math.cos(self.start.yaw_rad), math.sin(self.start.yaw_rad)
        x_s, y_s = self.start.x_m + c * x_e - s * y_e, self.start.y_m + s * x_e + c * y_e
        r, q = self.nav.frame.cell_of(x_s, y_s)
        h, w = self.field_m.shape
        window = self.field_m[
            max(0, r - NEAR_CELLS) : r + NEAR_CELLS + 1, max(0, q - NEAR_CELLS) : q + NEAR_CELLS + 1
        ]
        if not (0 <= r < h and 0 <= q < w) or window.size == 0:
            return math.inf
        return float(window.min())


Rule = Callable[[list[ScoredFrontier], random.Random], str]


def thesis_rule(offers: list[ScoredFrontier], rng: random.Random) -> str:
    return select_frontier(offers).frontier_id


def utility_rule(offers: list[ScoredFrontier], rng: random.Random) -> str:
    return order_by_utility(offers)[0].frontier_id


def best_score_rule(offers: list[ScoredFrontier], rng: random.Random) -> str:
    scored = [f for f in offers if f.score is not None]
    if not scored:
        return utility_rule(offers, rng)
    return max(scored, key=lambda f: (f.score or 0.0, f.utility)).frontier_id


def random_rule(offers: list[ScoredFrontier], rng: random.Random) -> str:
    return rng.choice(offers).frontier_id


RULES: dict[str, Rule] = {
    "thesis rule (0.3 / 0.1 / utility)": thesis_rule,
    "cost-utility best (nearest-frontier)": utility_rule,
    "highest score": best_score_rule,
    "random offer": random_rule,
}


def decisions_of(
    folder: Path, policy: str, per_episode: int | None = None
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """(result, decision) of every decision offering >= 2 frontiers, the first ``per_episode`` of each."""
    out = []
    for result_path in sorted(folder.glob("episodes/*/result.json")):
        result = json.loads(result_path.read_text())
        if result["policy"] != policy or result.get("failure_reason"):
            continue
        trajectory = json.loads((result_path.parent / "trajectory.json").read_text())
        offers = [d for d in trajectory["decisions"] if len(d.get("frontiers", [])) >= 2]
        out.extend((result, d) for d in offers[:per_episode])
    return out


VALUE_EXPONENTS = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0)
"""0 is nearest-frontier's choice (with the room discount); the policy's own is ValueConfig.exponent."""


Combination = Callable[[dict[str, float]], float]
"""An llm-value offer's value from its recorded contexts (source -> goal probability)."""


def has_evidence(row: dict[str, Any]) -> bool:
    """Scored from some context: llm-value rows with no source carry only the prior."""
    if "sources" in row:
        return bool(row["sources"])
    return row.get("score") is not None


def value_rule(rows: list[dict[str, Any]], exponent: float, value_of: Combination | None = None) -> str:
    """llm-value's selection from the recorded value (or ``value_of`` its recorded contexts),
    discount and utility of each offer."""
    config = ValueConfig(exponent=exponent)

    def of(row: dict[str, Any]) -> float:
        value = float(row["score"]) if value_of is None else value_of(row.get("sources") or {})
        return priority(value, float(row.get("discount", 1.0)), float(row["utility"]), config)

    return min(rows, key=lambda r: (-of(r), int(r["rank"])))["id"]


def _only(source: str) -> Combination:
    return lambda sources: float(sources.get(source, UNIFORM))


def _mean_without(source: str) -> Combination:
    return lambda sources: mean_of_contexts({k: v for k, v in sources.items() if k != source})


COMBINATIONS: dict[str, Combination] = {
    "mean of the contexts (the policy's)": mean_of_contexts,
    "views only": _only("views"),
    "map-objects only": _only("map-objects"),
    "region only": _only("region"),
    "mean without region": _mean_without("region"),
    "max of the contexts": lambda s: max(s.values()) if s else UNIFORM,
}
"""Other ways to combine an llm-value offer's recorded contexts (a missing one: the prior 1/6),
compared on the same decisions: which combination ranks the frontier nearer the goal higher."""


def truth_of(
    result: dict[str, Any], truths: dict[tuple[Any, ...], GoalTruth], settings: SimSettings
) -> GoalTruth | None:
    """The ground truth an episode ran with: its recorded start under today's view points, else the
    start drawn again under today's rule, else under the older rule; None when none matches."""
    scene, goal, index = result["scene"], result["goal"], int(result["episode_index"])
    start = result.get("start_scene")
    tries: list[tuple[bool, dict[str, float] | None]] = [(True, start)] if start else []
    tries += [(True, None), (False, None)]
    for current, given in tries:
        key = (scene, goal, index, current, json.dumps(given, sort_keys=True))
        if key not in truths:
            truths[key] = GoalTruth(scene, goal, index, settings, current, given)
        truth = truths[key]
        if abs(truth.geodesic_start_m - float(result["geodesic_start_m"])) <= 1e-6:
            return truth
    return None


def pairwise_auc(pairs: list[tuple[float, float]]) -> float:
    """pairs of (score of nearer, score of farther)."""
    if not pairs:
        return math.nan
    return sum(1.0 if a > b else 0.5 if a == b else 0.0 for a, b in pairs) / len(pairs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--policy", default="llm-frontier")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--per-episode",
        type=int,
        default=10,
        help="first N decisions of each episode (0: all); an agent circling in a long failed episode "
        "otherwise contributes hundreds of near-identical decisions",
    )
    args = parser.parse_args()
    settings = SimSettings()
    geometry = MapGeometry()
    rng = random.Random(args.seed)
    truths: dict[tuple[Any, ...], GoalTruth] = {}
    hits: dict[str, list[float]] = defaultdict(list)
    regrets: dict[str, list[float]] = defaultdict(list)
    chosen_hits: list[float] = []
    auc_pairs: list[tuple[float, float]] = []
    scores_near: list[float] = []
    scores_other: list[float] = []
    source_scores: dict[str, dict[str, float]] = defaultdict(dict)
    source_pairs: dict[str, list[tuple[float, float]]] = defaultdict(list)
    combination_pairs: dict[str, list[tuple[float, float]]] = defaultdict(list)
    combination_hits: dict[str, list[float]] = defaultdict(list)
    mismatched = used = offered = offered_scored = offered_unobserved = 0
    decisions = decisions_of(args.run_dir, args.policy, args.per_episode or None)
    for result, decision in decisions:
        offered += len(decision["frontiers"])
        offered_scored += sum(has_evidence(f) for f in decision["frontiers"])
        offered_unobserved += sum(
            not f.get("observations") and not f.get("views") and not has_evidence(f)
            for f in decision["frontiers"]
        )
        truth = truth_of(result, truths, settings)
        if truth is None:
            mismatched += 1  # the start could not be recomputed: skip rather than guess
            continue
        offers, distance = [], {}
        for f in decision["frontiers"]:
            m = CELL_ID.match(f["id"])
            if m is None:
                continue
            distance[f["id"]] = truth.distance_of_cell(int(m[1]), int(m[2]), geometry)
            offers.append(ScoredFrontier(f["id"], float(f["utility"]), f.get("score")))
            for source, value in (f.get("sources") or {}).items():
                source_scores[source][f["id"]] = float(value)
        finite = {k: v for k, v in distance.items() if math.isfinite(v)}
        if len(finite) < 2 or len(set(np.round(list(finite.values()), 2))) < 2:
            continue
        offers = [o for o in offers if o.frontier_id in finite]
        used += 1
        best = min(finite.values())
        for name, rule in RULES.items():
            pick = rule(offers, rng)
            hits[name].append(float(finite[pick] == best))
            regrets[name].append(finite[pick] - best)
        rows = [f for f in decision["frontiers"] if f["id"] in finite]
        if all("priority" in f for f in rows):  # llm-value: its rule again, at other exponents
            for exponent in VALUE_EXPONENTS:
                pick = value_rule(rows, exponent)
                name = f"llm-value rule, exponent {exponent:g}"
                hits[name].append(float(finite[pick] == best))
                regrets[name].append(finite[pick] - best)
            for name, value_of in COMBINATIONS.items():
                pick = value_rule(rows, ValueConfig().exponent, value_of)
                combination_hits[name].append(float(finite[pick] == best))
                values = {f["id"]: value_of(f.get("sources") or {}) for f in rows}
                combination_pairs[name] += [
                    (values[a], values[b])
                    for a in values
                    for b in values
                    if finite[a] < finite[b] - 0.25
                ]
        chosen = decision.get("chosen")
        if chosen in finite:
            chosen_hits.append(float(finite[chosen] == best))
        for source, by_id in source_scores.items():
            for a_id, a_score in by_id.items():
                for b_id, b_score in by_id.items():
                    if a_id in finite and b_id in finite and finite[a_id] < finite[b_id] - 0.25:
                        source_pairs[source].append((a_score, b_score))
        source_scores.clear()
        scored = [o for o in offers if o.score is not None]
        for a in scored:
            for b in scored:
                if finite[a.frontier_id] < finite[b.frontier_id] - 0.25:
                    auc_pairs.append((float(a.score or 0.0), float(b.score or 0.0)))
            (scores_near if finite[a.frontier_id] == best else scores_other).append(float(a.score or 0.0))
    print(
        f"{args.run_dir} policy {args.policy}: {len(decisions)} decisions with >= 2 offers, {used} used "
        f"(offers at different finite distances from the goal), {mismatched} skipped (start not recomputed); "
        f"of {offered} offered frontiers {offered_scored} had a score; unscored: {offered_unobserved} "
        f"with no observation attached, {offered - offered_scored - offered_unobserved} with observations "
        "but no object"
    )
    if not used:
        return
    print(f"{'rule':<40} {'picks nearest-to-goal':>22} {'mean regret (m)':>16}")
    for name in hits:
        print(f"{name:<40} {statistics.mean(hits[name]):>22.3f} {statistics.mean(regrets[name]):>16.2f}")
    if chosen_hits:
        print(f"{'(the choice recorded in the episode)':<40} {statistics.mean(chosen_hits):>22.3f}")
    print(
        f"score AUC (nearer frontier scored higher, pairs > 0.25 m apart): {pairwise_auc(auc_pairs):.3f} "
        f"over {len(auc_pairs)} pairs; mean P(goal) of the nearest offer "
        f"{statistics.mean(scores_near) if scores_near else math.nan:.3f} vs the others "
        f"{statistics.mean(scores_other) if scores_other else math.nan:.3f}"
    )
    for source, pairs in sorted(source_pairs.items()):
        print(f"  context {source!r}: AUC {pairwise_auc(pairs):.3f} over {len(pairs)} pairs")
    if combination_pairs:
        header = f"{'llm-value contexts combined as':<40} {'AUC, all offer pairs':>22}"
        print(f"{header} {'picks nearest-to-goal':>22}")
        for name, pairs in combination_pairs.items():
            print(f"{name:<40} {pairwise_auc(pairs):>22.3f} {statistics.mean(combination_hits[name]):>22.3f}")


if __name__ == "__main__":
    main()
