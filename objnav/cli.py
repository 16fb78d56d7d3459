"""The ``objnav`` command: serve, up, status, down, and the services' own commands.

Service command groups (``objnav sim ...``, ``objnav detector ...``, ``objnav run``,
...) live next to their service in ``services/<name>/cli.py`` and register
themselves through a ``register(subparsers)`` function; heavy imports (torch,
pybullet) happen inside their handlers, never here.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Any

COMMAND_MODULES = (
    "services.sim.cli",
    "services.mapper.cli",
    "services.planner.cli",
    "services.detector.cli",
    "services.scorer.cli",
    "services.orchestrator.cli",
)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from objnav.native import keep_freed_memory
    from objnav.registry import spec_of
    from objnav.settings import MEBIBYTE

    spec = spec_of(args.service)
    settings = spec.settings_class()()
    overrides: dict[str, Any] = {}
    if args.host:
        overrides["host"] = args.host
    if args.port:
        overrides["port"] = args.port
    settings = settings.model_copy(update=overrides)
    keep_freed_memory(
        settings.malloc_mmap_threshold_mib * MEBIBYTE, settings.malloc_trim_threshold_mib * MEBIBYTE
    )
    app = spec.app_factory()(settings)
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.resolved_port(),
        log_level=settings.log_level,
        timeout_graceful_shutdown=5,
    )
    return 0


def _up(args: argparse.Namespace) -> int:
    from objnav import procman
    from objnav.settings import StackSettings

    stack = StackSettings()
    try:
        rows = procman.up(stack)
    except RuntimeError as exc:
        print(f"objnav up failed: {exc}", file=sys.stderr)
        return 1
    print(procman.format_table(rows))
    print(f"\nlogs and pid files: {stack.run_dir.resolve()}   stop with: objnav down")
    return 0 if all(r.ready for r in rows) else 1


def _status(args: argparse.Namespace) -> int:
    from objnav import procman
    from objnav.settings import StackSettings

    rows = procman.status(StackSettings())
    if args.json:
        print(json.dumps([asdict(r) for r in rows], indent=2))
    else:
        print(procman.format_table(rows))
    return 0 if all(r.ready for r in rows) else 1


def _down(args: argparse.Namespace) -> int:
    from objnav import procman
    from objnav.settings import StackSettings

    stopped = procman.down(StackSettings())
    print("stopped: " + (", ".join(stopped) if stopped else "nothing was running"))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="objnav", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="run one service with uvicorn")
    serve.add_argument("service", help="sim, mapper, detector, scorer, planner or orchestrator")
    serve.add_argument("--host", default=None)
    serve.add_argument("--port", type=int, default=None)
    serve.set_defaults(handler=_serve)

    sub.add_parser("up", help="start redis-server and all services locally").set_defaults(handler=_up)
    status = sub.add_parser("status", help="health of every service")
    status.add_argument("--json", action="store_true", help="machine-readable output")
    status.set_defaults(handler=_status)
    sub.add_parser("down", help="stop what `objnav up` started").set_defaults(handler=_down)

    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    sys.exit(handler(args))
