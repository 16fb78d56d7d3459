"""``objnav mapper``: look at an episode's map through a running mapper service.

    objnav mapper frontiers EPISODE_ID [--url http://127.0.0.1:8102]
    objnav mapper objects EPISODE_ID [--category bed]
    objnav mapper png EPISODE_ID -o map.png [--full] [--scale 2]
    objnav mapper map EPISODE_ID -o map.npy      # (3, 960, 960) uint8: obstacle, explored, collision

Heavy imports happen inside the handlers.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from objnav.cli_errors import refused


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("mapper", help="an episode's frontiers, objects and map")
    sub = parser.add_subparsers(dest="mapper_command", required=True)
    for name, help_text, handler in (
        ("frontiers", "print the frontiers (JSON)", _frontiers),
        ("objects", "print the seen object instances (JSON)", _objects),
        ("png", "save the map picture", _png),
        ("map", "save the map channels as .npy", _map),
    ):
        cmd = sub.add_parser(name, help=help_text)
        cmd.add_argument("episode_id")
        cmd.add_argument("--url", default=None, help="mapper URL (default: the local mapper's port)")
        if name in ("png", "map"):
            cmd.add_argument(
                "-o", "--out", type=Path, default=Path(f"map.{'png' if name == 'png' else 'npy'}")
            )
        if name == "png":
            cmd.add_argument("--full", action="store_true", help="the whole map, not the local window")
            cmd.add_argument("--scale", type=int, default=1, choices=[1, 2, 3, 4])
        if name == "objects":
            cmd.add_argument("--category", default=None)
        cmd.set_defaults(handler=handler)


def _with_client(args: argparse.Namespace, use: Callable[[Any], int]) -> int:
    import httpx

    from objnav.clients.base import auth_headers
    from objnav.clients.mapper import MapperClient
    from objnav.errors import ObjnavError
    from objnav.settings import DEFAULT_PORTS, ServiceName
    from services.mapper.settings import MapperSettings

    url = args.url or f"http://127.0.0.1:{DEFAULT_PORTS[ServiceName.MAPPER]}"
    try:
        headers = auth_headers(MapperSettings().api_token)
        with httpx.Client(base_url=url, timeout=60.0, headers=headers) as http:
            return use(MapperClient(http))
    except ObjnavError as exc:
        return refused(f"objnav mapper {args.mapper_command}", exc)


def _frontiers(args: argparse.Namespace) -> int:
    def use(client: Any) -> int:
        print(client.frontiers(args.episode_id).model_dump_json(indent=2))
        return 0

    return _with_client(args, use)


def _objects(args: argparse.Namespace) -> int:
    def use(client: Any) -> int:
        print(client.objects(args.episode_id, args.category).model_dump_json(indent=2))
        return 0

    return _with_client(args, use)


def _png(args: argparse.Namespace) -> int:
    def use(client: Any) -> int:
        args.out.write_bytes(client.map_png(args.episode_id, full=args.full, scale=args.scale))
        print(args.out)
        return 0

    return _with_client(args, use)


def _map(args: argparse.Namespace) -> int:
    import numpy as np

    def use(client: Any) -> int:
        np.save(args.out, client.map_array(args.episode_id), allow_pickle=False)
        print(args.out)
        return 0

    return _with_client(args, use)
