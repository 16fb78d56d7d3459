"""A verified stop: the goal instance in view, within the success distance by depth, re-detected.

The planner answers ``stop`` once the agent is within reach of the goal instance's cells on the
map. Those cells can be wrong: a detection seen once and never again (a ghost), or a box that put
the goal on the furniture in front of it. Before the agent stops, the current frame must show a
detection of the goal category that lands on that instance (its cells within
:data:`MATCH_RADIUS_M` of the instance's) at a range, measured by depth (that of the most
confident such detection), within :data:`STOP_RANGE_M`: the success distance less a margin. Beyond
it, the agent moves closer while its moves bring the range down (at most :data:`MAX_APPROACH_MOVES`
forward moves without :data:`APPROACH_PROGRESS_M` of progress; turns towards it do not count);
within the success distance itself it stops once closer is not to be had (the last move failed, or
the moves are used up), beyond it the instance is dropped then. Not re-detected, the agent turns
towards the instance; facing it and still not re-detecting it, it looks down once (a low object
close by can lie below a level camera's view); not re-detected then either, the instance has
vanished on approach and is dropped (the agent looks up again if it looked down). Misses are
counted only on arrival, where the planner has brought the agent within reach, so no wall stands
between it and the instance: during the approach the loop cannot tell a ghost from an object a door
jamb hides.

Where the way closer is blocked (the last forward move failed, or the planner found the goal's
cells unreachable) and the instance lies within the success distance, the agent stops if it
re-detects the instance within that distance by depth (:func:`check_blocked_stop`): the planner's
own stop comes only within 0.75 m of the instance's cell (its goal region and reach), and a
goal behind a narrow door or a bulky piece of furniture is never reached that close.

Pure: takes the instance, the current frame's localised detections and the pose; returns what to
do. The loop (services/orchestrator/agent.py) carries it out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

from objnav.contracts.common import TILT_ANGLE_DEG, Action, Pose
from objnav.contracts.mapper import LocalisedDetection, ObjectInstance
from objnav.contracts.planner import PlanStatus

SUCCESS_DISTANCE_M = 1.0
"""ObjectNav's success distance (PROTOCOL.md; services/sim/gibson/protocol.py)."""
STOP_RANGE_M = 0.9
"""The verified stop's range by depth: the success distance less a margin for what the range does not
measure exactly. The range runs from the pose to the centre of a 5 cm cell of the agent's own map
(rotated against the scene's grid by the start heading), the success rule from the agent's cell to a
cell of the scene's goal channel; each grid adds up to 0.035 m, and a rendered object reaches to its
channel cells' outer edge. On the 125 Gibson training episodes with yolo (e089c08), 4 of the 13 stops
outside the success region were re-detected at 0.96-0.97 m; where the way closer is blocked the
success distance itself stands (:func:`check_blocked_stop`: no closer is possible)."""
MATCH_RADIUS_M = 0.75
"""A detection re-detects an instance when its cells come this close to the instance's."""
FACING_HALF_ANGLE_DEG = 25.0
"""The instance counts as in front of the camera within this bearing (a 30 degree turn from the
79 degree view's edge, so one more turn never overshoots it)."""
MAX_VERIFY_TURNS = 12
"""A full turn: an instance still not faced by then (the pose jumps) is dropped."""
MAX_APPROACH_MOVES = 3
"""Forward moves towards an instance re-detected beyond the stop range that bring its range down
by less than :data:`APPROACH_PROGRESS_M` before it is dropped (or, within the success distance,
stopped at)."""
APPROACH_PROGRESS_M = 0.1
"""A move closer that brings the range down by this much (a forward move is 0.25 m) is progress:
the count of moves closer starts again. On the 125 Gibson training episodes with yolo (acaae8f), 6
of the 34 drops were instances re-detected at about 1.8 m "after 3 moves closer": three moves of
0.25 m cannot cover the 0.9 m to the stop range, and the count then took in turns as well."""


class Verdict(StrEnum):
    STOP = "stop"
    ACT = "act"
    """Not yet: take ``action`` (turn towards it, look down, move closer) and check again."""
    DROP = "drop"
    """The instance vanished on approach: forget it, then ``action`` if any (look up), or explore."""


@dataclass
class GoalCheck:
    """Verification of one goal instance (reset when the agent heads for another)."""

    target_xy_m: tuple[float, float] | None = None
    turns: int = 0
    looked_down: bool = False
    approach_moves: int = 0
    """Forward moves closer since the range last fell by :data:`APPROACH_PROGRESS_M`."""
    approach_range_m: float | None = None
    """The range when the count of moves closer last started again."""
    log: list[dict[str, object]] = field(default_factory=list)

    def follow(self, instance: ObjectInstance) -> None:
        """Start over when the goal instance is another one than the one being checked."""
        xy = (instance.x_m, instance.y_m)
        if self.target_xy_m is None or math.dist(self.target_xy_m, xy) > MATCH_RADIUS_M:
            self.target_xy_m, self.turns, self.looked_down, self.approach_moves = xy, 0, False, 0
            self.approach_range_m = None


@dataclass(frozen=True)
class Decision:
    verdict: Verdict
    action: Action | None
    why: str


def _instance_points(
    instance: ObjectInstance, cell_size_m: float, origin_cell: tuple[int, int]
) -> list[tuple[float, float]]:
    """The instance's nearest cell (episode frame) and its centroid."""
    row, col = instance.nearest_cell
    nearest = ((col - origin_cell[1]) * cell_size_m, (origin_cell[0] - row) * cell_size_m)
    return [nearest, (instance.x_m, instance.y_m)]


def matches(detection: LocalisedDetection, instance_points: Sequence[tuple[float, float]], goal: str) -> bool:
    if detection.category != goal:
        return False
    seen = (detection.nearest_xy_m, detection.centroid_xy_m)
    return min(math.dist(a, b) for a in seen for b in instance_points) <= MATCH_RADIUS_M


def bearing_rad(pose: Pose, xy_m: tuple[float, float]) -> float:
    """Counter-clockwise angle from the heading to ``xy_m``, in (-pi, pi]."""
    angle = math.atan2(xy_m[1] - pose.y_m, xy_m[0] - pose.x_m) - pose.heading_rad
    return math.atan2(math.sin(angle), math.cos(angle))


def check_stop(
    check: GoalCheck,
    instance: ObjectInstance,
    localised: Sequence[LocalisedDetection],
    goal: str,
    pose: Pose,
    cell_size_m: float,
    origin_cell: tuple[int, int],
    collided: bool = False,
) -> Decision:
    """What to do where the planner would stop at ``instance`` (see the module's docstring).
    ``collided``: the last forward move failed."""
    points, nearest = _sighting(check, instance, localised, goal, cell_size_m, origin_cell)
    if nearest is not None:
        if nearest <= STOP_RANGE_M:
            return Decision(Verdict.STOP, Action.STOP, f"re-detected at {nearest:.2f} m by depth")
        if check.approach_range_m is None or nearest <= check.approach_range_m - APPROACH_PROGRESS_M:
            check.approach_range_m, check.approach_moves = nearest, 0  # closer: count afresh
        if nearest <= SUCCESS_DISTANCE_M and (collided or check.approach_moves >= MAX_APPROACH_MOVES):
            # within the success distance and no closer to be had: the margin asks only for a try
            tried = "the last move failed" if collided else f"after {check.approach_moves} moves closer"
            return Decision(Verdict.STOP, Action.STOP, f"re-detected at {nearest:.2f} m by depth, {tried}")
        if check.approach_moves < MAX_APPROACH_MOVES:
            decision = _towards(
                pose, points[0], f"re-detected at {nearest:.2f} m: closer", Action.MOVE_FORWARD
            )
            check.approach_moves += decision.action == Action.MOVE_FORWARD  # a turn towards it is no move
            return decision
        return _drop(pose, f"re-detected at {nearest:.2f} m after {MAX_APPROACH_MOVES} moves closer")
    bearing = bearing_rad(pose, points[0])
    if abs(bearing) > math.radians(FACING_HALF_ANGLE_DEG):
        if check.turns >= MAX_VERIFY_TURNS:
            return _drop(pose, f"not faced after {MAX_VERIFY_TURNS} turns")
        return _turn(check, bearing, "")
    if not check.looked_down:
        check.looked_down = True
        return Decision(Verdict.ACT, Action.LOOK_DOWN, "faced, not re-detected: look down")
    return _drop(pose, "faced and looked down, not re-detected")


def blocked_near(instance: ObjectInstance, status: PlanStatus, collided: bool) -> bool:
    """Whether the way to ``instance`` is blocked within the success distance of it: the last
    forward move failed, or the planner cannot reach the instance's goal region."""
    return instance.distance_m <= SUCCESS_DISTANCE_M and (collided or status == PlanStatus.UNREACHABLE)


def check_blocked_stop(
    check: GoalCheck,
    instance: ObjectInstance,
    localised: Sequence[LocalisedDetection],
    goal: str,
    pose: Pose,
    cell_size_m: float,
    origin_cell: tuple[int, int],
) -> Decision | None:
    """What to do where the way closer is blocked (:func:`blocked_near`): stop at the instance
    re-detected within the success distance by depth; turn towards it when it is out of view
    (the turns count towards :data:`MAX_VERIFY_TURNS` with the verified stop's); otherwise None,
    and the planner's action stands. Never drops the instance: it may be hidden by what blocks."""
    points, nearest = _sighting(check, instance, localised, goal, cell_size_m, origin_cell)
    if nearest is not None:
        if nearest <= SUCCESS_DISTANCE_M:
            why = f"way closer blocked; re-detected at {nearest:.2f} m by depth"
            return Decision(Verdict.STOP, Action.STOP, why)
        return None
    bearing = bearing_rad(pose, points[0])
    if abs(bearing) > math.radians(FACING_HALF_ANGLE_DEG) and check.turns < MAX_VERIFY_TURNS:
        return _turn(check, bearing, "way closer blocked; ")
    return None


def _sighting(
    check: GoalCheck,
    instance: ObjectInstance,
    localised: Sequence[LocalisedDetection],
    goal: str,
    cell_size_m: float,
    origin_cell: tuple[int, int],
) -> tuple[list[tuple[float, float]], float | None]:
    """Follow ``instance``; its points, and the range by depth at which this frame re-detects it
    (None: not re-detected): that of the most confident detection landing on it. A box localises
    from its central part's depth; a second, looser box of the same object (a toilet's box that takes
    in the cabinet beside it, a couch's that takes in the table in front) scores lower and puts its
    nearest cell on the furniture in front: on the 125 Gibson training episodes with yolo (e089c08),
    4 of the 13 stops outside the success region came from such a box, the tighter one beside it
    ranging 1.10-1.66 m where it ranged 0.67-0.96 m."""
    check.follow(instance)
    points = _instance_points(instance, cell_size_m, origin_cell)
    on_it = [d for d in localised if matches(d, points, goal)]
    if not on_it:
        return points, None
    best = max(on_it, key=lambda d: (d.confidence, -d.nearest_range_m))
    return points, best.nearest_range_m


def _turn(check: GoalCheck, bearing: float, why_prefix: str) -> Decision:
    """Turn towards an instance out of view (one more of ``check``'s turns)."""
    check.turns += 1
    turn = Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT
    why = f"{why_prefix}not in view (bearing {math.degrees(bearing):.0f} deg): turn"
    return Decision(Verdict.ACT, turn, why)


def _towards(pose: Pose, xy_m: tuple[float, float], why: str, move: Action) -> Decision:
    bearing = bearing_rad(pose, xy_m)
    if abs(bearing) > math.radians(FACING_HALF_ANGLE_DEG):
        return Decision(Verdict.ACT, Action.TURN_LEFT if bearing > 0 else Action.TURN_RIGHT, why + " (turn)")
    return Decision(Verdict.ACT, move, why)


def _drop(pose: Pose, why: str) -> Decision:
    """Drop; look up again first if the camera looks down (exploration maps best level)."""
    level = abs(pose.tilt_rad) < math.radians(TILT_ANGLE_DEG) / 2
    return Decision(Verdict.DROP, None if level or pose.tilt_rad > 0 else Action.LOOK_UP, why)
