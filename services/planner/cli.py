"""``objnav planner``: plan one step on a map file, or fetch an episode's debug picture.

    objnav planner plan --map map.npy --pose 0,0,0 --goal 480,520 [--kind object] [--local] [--json]
    objnav planner debug EPISODE_ID -o plan.png [--url http://127.0.0.1:8105]

``--map``: a ``.npy`` file (``allow_pickle`` off) or an objnav-encoded array, shape
(3, N, N), channels obstacle, explored, collision, bool or uint8 0/1. Heavy imports
happen inside the handlers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from objnav.cli_errors import refused


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("planner", help="plan on a map file; fetch an episode's debug.png")
    sub = parser.add_subparsers(dest="planner_command", required=True)
    plan = sub.add_parser("plan", help="the next action on a (3, N, N) map file")
    plan.add_argument("--map", required=True, type=Path, help=".npy or objnav-encoded (3, N, N) array")
    plan.add_argument("--pose", required=True, help="x_m,y_m,heading_rad in the episode frame")
    plan.add_argument("--goal", required=True, action="append", help="goal cell row,col (repeatable)")
    plan.add_argument("--kind", default="object", choices=["object", "frontier", "point"])
    plan.add_argument("--cell-size", type=float, default=0.05, help="metres per cell")
    plan.add_argument("--local", action="store_true", help="plan in this process (no service)")
    plan.add_argument("--url", default=None, help="planner URL (default: the local planner's port)")
    plan.add_argument("--json", action="store_true", help="print the whole response as JSON")
    plan.set_defaults(handler=_plan)
    debug = sub.add_parser("debug", help="save the debug picture of an episode's last plan")
    debug.add_argument("episode_id")
    debug.add_argument("-o", "--out", type=Path, default=Path("plan.png"))
    debug.add_argument("--url", default=None, help="planner URL (default: the local planner's port)")
    debug.set_defaults(handler=_debug)


def _auth() -> dict[str, str]:
    from objnav.clients.base import auth_headers
    from services.planner.settings import PlannerSettings

    return auth_headers(PlannerSettings().api_token)


def _url(url: str | None) -> str:
    from objnav.settings import DEFAULT_PORTS, ServiceName

    return url or f"http://127.0.0.1:{DEFAULT_PORTS[ServiceName.PLANNER]}"


def _load_map(path: Path) -> Any:
    import numpy as np

    from objnav.encoding import decode_array

    data = path.read_bytes()
    if data[:6] == b"\x93NUMPY":
        return np.load(path, allow_pickle=False)
    return decode_array(data, name=str(path))


def _plan(args: argparse.Namespace) -> int:
    import httpx

    from objnav.clients.planner import PlannerClient
    from objnav.contracts.common import Pose
    from objnav.contracts.planner import Goal, GoalKind, InlinePlanRequest
    from objnav.errors import ObjnavError
    from services.planner.local import LocalPlannerClient
    from services.planner.planning import layout_of_array

    try:
        x_m, y_m, heading_rad = (float(v) for v in args.pose.split(","))
        cells = [tuple(int(v) for v in g.split(",")) for g in args.goal]
        request = InlinePlanRequest(
            pose=Pose(x_m=x_m, y_m=y_m, heading_rad=heading_rad),
            goal=Goal(kind=GoalKind(args.kind), cells=cells),
            cell_size_m=args.cell_size,
        )
        layout = layout_of_array(_load_map(args.map), args.cell_size)
        if args.local:
            response = LocalPlannerClient().plan_inline(request, layout)
        else:
            with httpx.Client(base_url=_url(args.url), timeout=60.0, headers=_auth()) as http:
                response = PlannerClient(http).plan_inline(request, layout)
    except (ValueError, OSError) as exc:
        print(f"objnav planner plan: {exc}", file=sys.stderr)
        return 2
    except ObjnavError as exc:
        return refused("objnav planner plan", exc)
    if args.json:
        print(response.model_dump_json(indent=2))
    else:
        action = response.action.value if response.action else "-"
        remaining = "-" if response.remaining_m is None else f"{response.remaining_m:.2f} m"
        print(f"{action}  status {response.status.value}  remaining {remaining}  "
              f"short-term goal {response.short_term_goal_cell}")
        for note in response.notes:
            print(f"  note: {note}")
    return 0


def _debug(args: argparse.Namespace) -> int:
    import httpx

    from objnav.clients.planner import PlannerClient
    from objnav.errors import ObjnavError

    try:
        with httpx.Client(base_url=_url(args.url), timeout=60.0, headers=_auth()) as http:
            png = PlannerClient(http).debug_png(args.episode_id)
    except ObjnavError as exc:
        return refused("objnav planner debug", exc)
    args.out.write_bytes(png)
    print(f"wrote {args.out} ({len(png)} bytes)")
    return 0
