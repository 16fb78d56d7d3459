"""SemExp ``*_info.pbz2`` -> objnav's own house files, read once, written atomically.

Layout under the scene folder::

    <House>/house.json       {"format", "house", "source", "cell_size_m", "categories", "floors"}
    <House>/floor_<k>.npz    navigable (H, W) bool, objects (15, H, W) bool (SemExp orientation)
    imports.json             {"<file name>": {"sha256", "houses"}} (which files were imported)

A file is validated whole before anything is written; each house appears by one
rename of a complete folder, so a failure leaves no half-imported house behind.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import re
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from objnav.contracts.gibson import (
    HOUSE_NAME_PATTERN,
    SEMEXP_CATEGORIES,
    SEMEXP_CELL_SIZE_M,
    SEMEXP_CHANNELS,
    GibsonError,
    scene_id_of,
)
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from objnav.files import file_sha256
from services.sim.gibson.housemap import HouseMap
from services.sim.gibson.safe_pickle import load_bz2_pickle

FORMAT = "objnav-gibson-v1"
MAX_MAP_SIDE = 4096
REQUIRED_KEYS = ("floor_height", "sem_map", "origin")
INFO_GLOB = "*_info.pbz2"


def _bad(
    path: Path, message: str, code: GibsonError = GibsonError.GIBSON_FILE_INVALID, **details: Any
) -> ObjnavError:
    return ObjnavError(code, f"{path.name}: {message}", file=str(path), **details)


def _floor(path: Path, house: str, floor: Any, entry: Any) -> HouseMap:
    where = f"{house}[{floor!r}]"
    if not isinstance(entry, dict):
        raise _bad(path, f"{where} is a {type(entry).__name__}, expected a dict", house=house)
    missing = [k for k in REQUIRED_KEYS if k not in entry]
    if missing:
        raise _bad(path, f"{where} lacks {missing}", house=house)
    sem = entry["sem_map"]
    if not isinstance(sem, np.ndarray) or sem.ndim != 3 or sem.dtype.kind not in "biuf":
        desc = (
            f"{sem.dtype} array of shape {sem.shape}" if isinstance(sem, np.ndarray) else type(sem).__name__
        )
        raise _bad(
            path,
            f"{where}.sem_map is a {desc}, expected numeric (16, H, W)",
            GibsonError.GIBSON_CHANNELS,
            house=house,
        )
    channels, h, w = sem.shape
    if channels != SEMEXP_CHANNELS:
        kind = "missing" if channels < SEMEXP_CHANNELS else "extra"
        raise _bad(
            path,
            f"{where}.sem_map has {channels} channels ({kind}); expected {SEMEXP_CHANNELS}: "
            f"navigable + {', '.join(SEMEXP_CATEGORIES)}",
            GibsonError.GIBSON_CHANNELS,
            house=house,
            channels=int(channels),
        )
    if not (1 <= h <= MAX_MAP_SIDE and 1 <= w <= MAX_MAP_SIDE):
        raise _bad(
            path,
            f"{where}.sem_map is {h}x{w} cells, expected 1..{MAX_MAP_SIDE} a side",
            GibsonError.GIBSON_CHANNELS,
            house=house,
        )
    if not np.isfinite(sem).all() or sem.min() < 0 or sem.max() > 1:
        raise _bad(
            path, f"{where}.sem_map holds values outside 0..1", GibsonError.GIBSON_CHANNELS, house=house
        )
    grids = sem > 0.5
    if not grids[0].any():
        raise _bad(path, f"{where} has no navigable cell", GibsonError.GIBSON_CHANNELS, house=house)
    origin = np.asarray(entry["origin"]) if isinstance(entry["origin"], np.ndarray | list | tuple) else None
    if (
        origin is None
        or origin.shape != (2,)
        or origin.dtype.kind not in "iuf"
        or not np.isfinite(origin).all()
        or (origin != np.round(origin)).any()
        or np.abs(origin).max() > 10**7
    ):
        raise _bad(path, f"{where}.origin must be 2 whole numbers of cm", house=house)
    height = entry["floor_height"]
    if not isinstance(height, int | float | np.floating | np.integer) or not math.isfinite(float(height)):
        raise _bad(path, f"{where}.floor_height must be a finite number of metres", house=house)
    return HouseMap(house, int(floor), float(height), (int(origin[0]), int(origin[1])), grids[0], grids[1:])


def parse_info(path: Path, data: Any) -> list[HouseMap]:
    """Validate SemExp's dict (house -> floor -> entry) and turn it into house maps."""
    if not isinstance(data, dict) or not data:
        raise _bad(path, f"holds a {type(data).__name__}, expected a non-empty dict of houses")
    out = []
    for house, floors in data.items():
        if not isinstance(house, str) or not re.fullmatch(HOUSE_NAME_PATTERN, house):
            raise _bad(path, f"house name {house!r} is not a plain name")
        if not isinstance(floors, dict) or not floors:
            raise _bad(path, f"{house} holds no floors", house=house)
        for floor, entry in floors.items():
            if (
                isinstance(floor, bool)
                or not isinstance(floor, int | np.integer)
                or not 0 <= int(floor) < 1000
            ):
                raise _bad(path, f"{house}: floor index {floor!r} is not 0..999", house=house)
            out.append(_floor(path, house, floor, entry))
    return out


def read_info(path: Path) -> list[HouseMap]:
    """Read and validate a SemExp ``*_info.pbz2`` file (never ``pickle.load``)."""
    return parse_info(path, load_bz2_pickle(path))


@contextlib.contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / ".import.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _write_house(out_dir: Path, house: str, floors: list[HouseMap], source: dict[str, str]) -> None:
    tmp = out_dir / f".tmp-{house}-{uuid.uuid4().hex[:8]}"
    old = out_dir / f".old-{house}-{uuid.uuid4().hex[:8]}"
    final = out_dir / house
    try:
        tmp.mkdir()
        meta: dict[str, Any] = {
            "format": FORMAT,
            "house": house,
            "source": source,
            "cell_size_m": SEMEXP_CELL_SIZE_M,
            "categories": list(SEMEXP_CATEGORIES),
            "floors": {},
        }
        for m in floors:
            name = f"floor_{m.floor}.npz"
            np.savez_compressed(tmp / name, navigable=m.navigable_map, objects=m.objects_map)
            meta["floors"][str(m.floor)] = {
                "file": name,
                "floor_height_m": m.floor_height_m,
                "origin_cm": list(m.origin_cm),
                "shape": list(m.shape),
            }
        (tmp / "house.json").write_text(json.dumps(meta, indent=1))
        if final.exists():
            final.rename(old)
        tmp.rename(final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old.exists() and not final.exists():
            old.rename(final)
        raise
    shutil.rmtree(old, ignore_errors=True)


def import_info(path: Path, out_dir: Path) -> list[str]:
    """Import every house of a SemExp file into ``out_dir``; returns the scene ids written."""
    maps = read_info(path)  # everything validated before anything is written
    source = {"file": path.name, "sha256": file_sha256(path)}
    by_house: dict[str, list[HouseMap]] = {}
    for m in maps:
        by_house.setdefault(m.house, []).append(m)
    with _locked(out_dir):
        for house, floors in by_house.items():
            _write_house(out_dir, house, floors, source)
        manifest = _read_manifest(out_dir)
        manifest[path.name] = {"sha256": source["sha256"], "houses": sorted(by_house)}
        tmp = out_dir / f".imports-{uuid.uuid4().hex[:8]}.json"
        tmp.write_text(json.dumps(manifest, indent=1))
        tmp.replace(out_dir / "imports.json")
    return [scene_id_of(m.house, m.floor) for m in maps]


def _read_manifest(out_dir: Path) -> dict[str, Any]:
    try:
        data = json.loads((out_dir / "imports.json").read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def imported_houses(out_dir: Path) -> list[str]:
    if not out_dir.is_dir():
        return []
    return sorted(p.name for p in out_dir.iterdir() if (p / "house.json").is_file())


def load_house(out_dir: Path, house: str, floor: int = 0) -> HouseMap:
    """One imported floor; UNKNOWN_SCENE naming the known houses or floors otherwise."""
    scene = scene_id_of(house, floor)
    folder = out_dir / house
    try:
        meta = json.loads((folder / "house.json").read_text())
    except FileNotFoundError:
        raise ObjnavError(
            SimError.UNKNOWN_SCENE,
            f"unknown Gibson house {house!r} (imported: {', '.join(imported_houses(out_dir)) or 'none'})",
            scene=scene,
            known=imported_houses(out_dir),
        ) from None
    except (OSError, ValueError) as exc:
        raise ObjnavError(
            GibsonError.GIBSON_FILE_INVALID, f"{folder}/house.json: {exc}", scene=scene
        ) from None
    entry = meta.get("floors", {}).get(str(floor))
    if meta.get("format") != FORMAT or entry is None:
        if meta.get("format") == FORMAT:
            raise ObjnavError(
                SimError.UNKNOWN_SCENE,
                f"Gibson house {house!r} has no floor {floor} (floors: {', '.join(sorted(meta['floors']))})",
                scene=scene,
                floors=sorted(meta["floors"]),
            )
        raise ObjnavError(GibsonError.GIBSON_FILE_INVALID, f"{folder}: not {FORMAT}", scene=scene)
    with np.load(folder / entry["file"], allow_pickle=False) as arrays:
        navigable, objects = arrays["navigable"].astype(bool), arrays["objects"].astype(bool)
    return HouseMap(
        house, floor, float(entry["floor_height_m"]), tuple(entry["origin_cm"]), navigable, objects
    )


def ensure_house(data_dir: Path, out_dir: Path, house: str, floor: int = 0) -> HouseMap:
    """The imported floor, importing the data folder's ``*_info.pbz2`` files not yet imported
    (each file is read once: ``imports.json`` records its hash)."""
    if not (out_dir / house / "house.json").is_file():
        manifest = _read_manifest(out_dir)
        for path in sorted(data_dir.glob(INFO_GLOB)) if data_dir.is_dir() else []:
            done = manifest.get(path.name, {})
            if done.get("sha256") == file_sha256(path):
                continue
            import_info(path, out_dir)
            if (out_dir / house / "house.json").is_file():
                break
        if not (out_dir / house / "house.json").is_file() and not any(data_dir.glob(INFO_GLOB)):
            raise ObjnavError(
                SimError.UNKNOWN_SCENE,
                f"unknown Gibson house {house!r}: no SemExp {INFO_GLOB} in {data_dir} "
                f"(set OBJNAV_SIM_GIBSON_DATA) and none imported into {out_dir}",
                scene=scene_id_of(house, floor),
            )
    return load_house(out_dir, house, floor)


def all_scene_ids(data_dir: Path, out_dir: Path) -> list[str]:
    """Every floor of every house, after importing the data folder's files not yet imported."""
    manifest = _read_manifest(out_dir)
    for path in sorted(data_dir.glob(INFO_GLOB)) if data_dir.is_dir() else []:
        if manifest.get(path.name, {}).get("sha256") != file_sha256(path):
            import_info(path, out_dir)
    ids = []
    for house in imported_houses(out_dir):
        meta = json.loads((out_dir / house / "house.json").read_text())
        ids += [scene_id_of(house, int(f)) for f in sorted(meta["floors"], key=int)]
    return ids
