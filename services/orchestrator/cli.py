"""``objnav run`` (one episode), ``objnav eval`` (a run of many), ``objnav worker`` (a run's worker).

By default the orchestrator talks to the running services (``objnav up``) at the URLs of
its settings (``OBJNAV_ORCHESTRATOR_*_URL``); ``--in-process`` runs every core in this
process instead (no HTTP, no Redis for the episode; ``eval`` still queues through Redis).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from objnav.cli_errors import refused
from objnav.contracts.orchestrator import GOAL_MIN_FRAMES, DetectorKind, Policy, StopRule

if TYPE_CHECKING:
    from objnav.errors import ObjnavError

DEFAULT_SCENE = "procgen:100000"
"""The first validation house: the README's main job runs there."""


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--detector", choices=[d.value for d in DetectorKind], default=DetectorKind.YOLO.value
    )
    parser.add_argument("--max-steps", type=int, default=500, help="episode limit (protocol: 500)")
    parser.add_argument(
        "--goal-min-frames",
        type=int,
        default=GOAL_MIN_FRAMES,
        help=f"go to a goal once it was seen in this many frames (default {GOAL_MIN_FRAMES}; 1: first sight)",
    )
    parser.add_argument(
        "--stop-rule",
        choices=[r.value for r in StopRule],
        default=StopRule.VERIFIED.value,
        help="verified: stop at a goal re-detected in view within 1 m by depth, drop one that vanishes "
        "(default); planner: stop where the planner reaches the goal's cells (before issue 19)",
    )
    parser.add_argument(
        "--in-process", action="store_true", help="run every core in this process instead of the services"
    )


def register(subparsers: Any) -> None:
    run = subparsers.add_parser("run", help="run one episode and write its results and pictures")
    run.add_argument("--scene", default=DEFAULT_SCENE, help="procgen:<seed> or file:<name>")
    run.add_argument(
        "--goal", default="bed", help="goal category (chair, couch, potted plant, bed, toilet, tv)"
    )
    run.add_argument("--episode", type=int, default=0, help="episode index (picks the start)")
    run.add_argument("--policy", choices=[p.value for p in Policy], default=Policy.LLM_FRONTIER.value)
    run.add_argument("--seed", type=int, default=0, help="seed of the policy's own randomness")
    run.add_argument("--out", type=Path, default=Path("runs/demo"))
    run.add_argument("--no-animation", action="store_true", help="skip animation.gif")
    run.add_argument("--viewer", action="store_true", help="print the URL of the episode's live page")
    _add_common(run)
    run.set_defaults(handler=_run)

    evaluate = subparsers.add_parser("eval", help="evaluate policies on many episodes (resumable)")
    evaluate.add_argument(
        "--scenes", default=None, help="procgen:A-B or a comma list (gibson:<House>, file:<name>, ...)"
    )
    evaluate.add_argument(
        "--episodes-file",
        type=Path,
        default=None,
        help="Habitat ObjectNav episodes (.json.gz or .json), run exactly as given; with or without --scenes",
    )
    evaluate.add_argument("--goals", default="all", help="goals of the --scenes episodes ('all' or a list)")
    evaluate.add_argument("--episodes-per-goal", type=int, default=1, help="per scene and goal of --scenes")
    evaluate.add_argument("--policy", action="append", choices=[p.value for p in Policy], dest="policies")
    evaluate.add_argument("--workers", type=int, default=1, help="worker processes to start here (0: none)")
    evaluate.add_argument("--run-id", default=None, help="default: derived from the arguments")
    evaluate.add_argument(
        "--claim-idle-s", type=float, default=120.0, help="workers redo episodes idle this long"
    )
    evaluate.add_argument("--out", type=Path, required=True)
    evaluate.add_argument(
        "--report", action="store_true", help="queue and run nothing: write the outputs of what has finished"
    )
    evaluate.add_argument(
        "--restore",
        type=Path,
        default=None,
        help="results.jsonl of this run written elsewhere (its Redis lost): those episodes are not run again",
    )
    _add_common(evaluate)
    evaluate.set_defaults(handler=_eval)

    worker = subparsers.add_parser("worker", help="take episodes of a run from Redis and run them")
    worker.add_argument("--run-id", default=None, help="default: every run queued in Redis")
    worker.add_argument("--forever", action="store_true", help="wait for new episodes instead of exiting")
    worker.add_argument("--claim-idle-s", type=float, default=120.0, help="redo episodes idle this long")
    worker.add_argument("--in-process", action="store_true")
    worker.add_argument(
        "--wait-for-run-s", type=float, default=0.0, help="wait this long for --run-id to be queued"
    )
    worker.add_argument(
        "--detector",
        choices=[d.value for d in DetectorKind],
        default=None,
        help="build this detector's ports (in process: load the models) before the first episode",
    )
    worker.set_defaults(handler=_worker)


def _run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError
    from tqdm import tqdm

    from objnav.contracts.orchestrator import EpisodeSpec
    from objnav.errors import CommonError, InvalidValueError, ObjnavError
    from services.orchestrator.outputs import run_episode
    from services.orchestrator.settings import OrchestratorSettings
    from services.orchestrator.wiring import http_ports, local_ports

    try:
        spec = EpisodeSpec(
            scene=args.scene,
            goal=args.goal,
            episode_index=args.episode,
            policy=Policy(args.policy),
            detector=DetectorKind(args.detector),
            seed=args.seed,
            max_steps=args.max_steps,
            goal_min_frames=args.goal_min_frames,
            stop_rule=StopRule(args.stop_rule),
        )
    except ValidationError as exc:
        return _refused(InvalidValueError(exc))
    detector = DetectorKind(args.detector)
    wiring = local_ports(detector) if args.in_process else http_ports(OrchestratorSettings(), detector)
    bar = tqdm(total=spec.max_steps, unit="step", desc=f"{spec.policy.value} -> {spec.goal}", file=sys.stderr)

    def progress(step: int, distance_m: float, goal: dict[str, Any] | None) -> None:
        bar.n = step
        kind = goal.get("kind") if goal else "-"
        bar.set_postfix_str(f"travelled {distance_m:.1f} m, goal {kind}", refresh=True)

    if args.viewer and args.in_process:
        message = "--viewer shows episodes run through the services: drop --in-process"
        return _refused(ObjnavError(CommonError.VALIDATION_ERROR, message))
    hook = _viewer_hook(OrchestratorSettings(), bar) if args.viewer else None
    try:
        with wiring as wired:
            result = run_episode(
                wired, spec, args.out, animate=not args.no_animation, progress=progress, extra_hook=hook
            )
    except ObjnavError as exc:
        bar.close()
        return _refused(exc)
    bar.close()
    verdict = "SUCCESS" if result.success else "failure"
    print(
        f"{verdict}: {spec.policy.value} in {spec.scene} looking for a {spec.goal}: {result.steps} steps, "
        f"SPL {result.spl:.3f}, distance to goal {result.dtg_m:.2f} m, path {result.path_length_m:.1f} m"
        + (f" [system failure: {result.failure_reason}]" if result.failure_reason else "")
    )
    print(
        f"results: {args.out.resolve()}/ (result.json, trajectory.json, topdown.png"
        + ("" if args.no_animation else ", animation.gif")
        + ")"
    )
    return 0 if not result.failure_reason else 1


def viewer_url(settings: Any, episode_id: str) -> str:
    """The live page of an episode on the orchestrator of ``settings`` (0.0.0.0 shown as 127.0.0.1)."""
    host = "127.0.0.1" if settings.host in ("0.0.0.0", "::") else settings.host
    return f"http://{host}:{settings.resolved_port()}/viewer/episodes/{episode_id}"


def _viewer_hook(settings: Any, bar: Any) -> Any:
    """Prints the live page's URL once the episode exists (its first step)."""
    import httpx

    shown: list[str] = []

    def hook(state: Any, _: Any) -> None:
        if shown:
            return
        shown.append(state.episode_id)
        url = viewer_url(settings, state.episode_id)
        try:
            up = httpx.get(url.split("/viewer/")[0] + "/healthz", timeout=1.0).status_code == 200
        except httpx.HTTPError:
            up = False
        note = "" if up else " (no orchestrator answers there: start the services with `objnav up`)"
        bar.write(f"viewer: {url}{note}", file=sys.stderr)

    return hook


def _refused(exc: ObjnavError) -> int:
    return refused("objnav run", exc)


def _eval(args: argparse.Namespace) -> int:
    from services.orchestrator.runs import run_evaluation

    return run_evaluation(args)


def _worker(args: argparse.Namespace) -> int:
    from services.orchestrator.runs import run_worker

    detector = DetectorKind(args.detector) if args.detector else None
    return run_worker(
        args.run_id, args.in_process, args.forever, args.claim_idle_s, args.wait_for_run_s, detector
    )
