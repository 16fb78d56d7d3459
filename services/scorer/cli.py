"""``objnav score``: score groups of images for a goal (offline analysis through the scorer service).

    objnav score --goal bed a.png b.png               # one group
    objnav score --goal bed --group DIR1 --group DIR2  # compare groups (one per folder)
    objnav score --goal bed --local a.png             # no scorer service: load the model here

Heavy imports happen inside the handler.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from objnav.cli_errors import refused

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
FILES_GROUP = "images"


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "score", help="score images for a goal: detections, description, language-model probability"
    )
    parser.add_argument("images", nargs="*", type=Path, help="PNG/JPEG files: one group named 'images'")
    parser.add_argument("--goal", required=True, help="goal word, e.g. bed")
    parser.add_argument(
        "--group",
        action="append",
        type=Path,
        default=[],
        metavar="DIR",
        help="a folder of images as one group (repeatable)",
    )
    parser.add_argument("--mode", default=None, help="thesis, label, label-calibrated or embedding")
    parser.add_argument("--labels", default=None, help="comma-separated label set (default: the 6 goals)")
    parser.add_argument("--url", default=None, help="scorer URL (default: the local scorer's port)")
    parser.add_argument(
        "--local",
        action="store_true",
        help="run the scorer in this process (the detector service is still used)",
    )
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the scorer")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(handler=_score)


def collect_groups(images: list[Path], folders: list[Path]) -> dict[str, list[Path]]:
    groups: dict[str, list[Path]] = {}
    if images:
        groups[FILES_GROUP] = list(images)
    for folder in folders:
        if not folder.is_dir():
            raise SystemExit(f"--group {folder}: not a folder")
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise SystemExit(f"--group {folder}: no .png/.jpg images in it")
        name = folder.resolve().name or str(folder)
        while name in groups:
            name += "'"
        groups[name] = files
    if not groups:
        raise SystemExit("give image files or --group DIR")
    return groups


def format_table(result: Any) -> str:
    """A readable table of a ScoreFramesResponse."""
    lines = [
        f"goal: {result.goal}   mode: {result.mode}   model: {result.model}   "
        f"detector: {result.detector_model or '-'}",
        "",
        f"{'group':<16} {'frames':>6} {'P(goal)':>8}  {'best label':<20} objects",
    ]
    for group in sorted(result.groups, key=lambda g: -g.score.goal_probability):
        score = group.score
        best = max(score.distribution.items(), key=lambda kv: kv[1])
        objects = ", ".join(
            f"{o.name} x{o.frames}" if o.frames > 1 else o.name for o in score.description.objects
        )
        flag = " (nothing detected: uniform)" if score.empty else ""
        lines.append(
            f"{group.group:<16} {len(group.frames):>6} {score.goal_probability:>8.3f}  "
            f"{best[0] + f' ({best[1]:.2f})':<20} {objects or '-'}{flag}"
        )
    return "\n".join(lines)


def _score(args: argparse.Namespace) -> int:
    import httpx

    from objnav.clients.base import auth_headers
    from objnav.clients.detector import DetectorClient
    from objnav.clients.scorer import ScorerClient
    from objnav.contracts.scorer import ScoreOptions, UploadedImage
    from objnav.errors import ObjnavError
    from services.scorer.settings import ScorerSettings

    groups = collect_groups(args.images, args.group)
    payload: dict[str, list[Any]] = {}
    for name, paths in groups.items():
        try:
            payload[name] = [UploadedImage(p.name, p.read_bytes(), _media_type(p)) for p in paths]
        except OSError as exc:
            raise SystemExit(f"cannot read {exc.filename}: {exc.strerror}") from None
    labels = [x.strip() for x in args.labels.split(",")] if args.labels else None
    options = ScoreOptions(goal=args.goal, mode=args.mode, labels=labels)
    settings = ScorerSettings()
    try:
        if args.local:
            from services.scorer.local import LocalScorer

            with httpx.Client(
                base_url=settings.detector_url,
                timeout=settings.detector_timeout_s,
                headers=auth_headers(settings.api_token),
            ) as http:
                result = LocalScorer(settings, DetectorClient(http)).score_frames(options, payload)
        else:
            url = args.url or f"http://127.0.0.1:{settings.resolved_port()}"
            headers = auth_headers(settings.api_token)
            with httpx.Client(base_url=url, timeout=args.timeout, headers=headers) as http:
                result = ScorerClient(http).score_frames(options, payload)
    except ObjnavError as exc:
        return refused("objnav score", exc)
    print(result.model_dump_json(indent=2) if args.json else format_table(result))
    return 0


def _media_type(path: Path) -> str:
    return "image/png" if path.suffix.lower() == ".png" else "image/jpeg"
