"""The safe importer: real SemExp data in, typed errors for every kind of bad file, nothing half-written."""

from __future__ import annotations

import bz2
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from objnav.cli import main as objnav_main
from objnav.contracts.gibson import GibsonError
from objnav.contracts.sim import SimError
from objnav.errors import ObjnavError
from services.sim.gibson.importer import ensure_house, import_info, imported_houses, load_house, read_info
from services.sim.gibson.safe_pickle import load_bz2_pickle

TRAIN_HOUSES = 25


def _entry(channels: int = 16, shape: tuple[int, int] = (6, 8)) -> dict[str, Any]:
    sem = np.zeros((channels, *shape))
    sem[0, 1:5, 1:7] = 1.0
    if channels > 4:
        sem[4, 2:4, 2:3] = 1.0  # a bed
    return {"floor_height": 0.0, "sem_map": sem, "origin": np.array([-100, 250])}


def _write(path: Path, data: Any) -> Path:
    path.write_bytes(bz2.compress(pickle.dumps(data, protocol=4)))
    return path


def _code(exc: pytest.ExceptionInfo[ObjnavError]) -> str:
    return exc.value.code


class Evil:
    def __reduce__(self) -> tuple[Any, ...]:
        return (Path.touch, (Path("/tmp/objnav-gibson-pwned"),))


def test_train_file_references_only_numpy_reconstruction(gibson_file: Path) -> None:
    data = load_bz2_pickle(gibson_file)
    assert len(data) == TRAIN_HOUSES
    assert data["Allensville"][0]["sem_map"].shape == (16, 234, 216)


def test_import_writes_every_house_and_reads_back_the_same_maps(
    gibson_file: Path, gibson_scene_dir: Path
) -> None:
    houses = imported_houses(gibson_scene_dir)
    assert len(houses) == TRAIN_HOUSES and "Allensville" in houses and "Lakeville" in houses
    raw = load_bz2_pickle(gibson_file)["Allensville"][0]
    m = load_house(gibson_scene_dir, "Allensville")
    assert m.shape == (234, 216) and m.origin_cm == (-875, -196) and m.floor_height_m == 0.0
    assert np.array_equal(m.navigable_map, raw["sem_map"][0] > 0.5)
    assert np.array_equal(m.objects_map, raw["sem_map"][1:] > 0.5)
    manifest = json.loads((gibson_scene_dir / "imports.json").read_text())
    assert len(manifest["train_info.pbz2"]["houses"]) == TRAIN_HOUSES
    assert not [p for p in gibson_scene_dir.iterdir() if p.name.startswith((".tmp-", ".old-"))]


def test_navigable_areas_match_provenance(gibson_scene_dir: Path) -> None:
    area = {
        h: load_house(gibson_scene_dir, h).navigable_map.sum() * 0.05**2 for h in ("Benevolence", "Lakeville")
    }
    assert round(area["Benevolence"]) == 17 and round(area["Lakeville"]) == 98


def test_foreign_global_is_refused_and_never_called(tmp_path: Path) -> None:
    marker = Path("/tmp/objnav-gibson-pwned")
    marker.unlink(missing_ok=True)
    path = _write(tmp_path / "evil_info.pbz2", {"Evil": {0: {"sem_map": Evil()}}})
    with pytest.raises(ObjnavError) as exc:
        import_info(path, tmp_path / "out")
    assert _code(exc) == GibsonError.GIBSON_FOREIGN_GLOBAL
    assert "pathlib" in exc.value.message
    assert not marker.exists()
    assert imported_houses(tmp_path / "out") == []


def test_object_arrays_and_array_subclasses_are_refused(tmp_path: Path) -> None:
    obj = _write(tmp_path / "obj_info.pbz2", {"H": {0: {"sem_map": np.array([1, "a"], dtype=object)}}})
    with pytest.raises(ObjnavError) as exc:
        read_info(obj)
    assert _code(exc) == GibsonError.GIBSON_FILE_INVALID and "object dtype" in exc.value.message
    masked = _write(tmp_path / "ma_info.pbz2", {"H": {0: {"sem_map": np.ma.masked_array([1.0])}}})
    with pytest.raises(ObjnavError) as exc:
        read_info(masked)
    assert _code(exc) == GibsonError.GIBSON_FOREIGN_GLOBAL


def test_truncated_and_corrupt_files(gibson_file: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut_info.pbz2"
    cut.write_bytes(gibson_file.read_bytes()[:50_000])
    with pytest.raises(ObjnavError) as exc:
        import_info(cut, tmp_path / "out")
    assert _code(exc) == GibsonError.GIBSON_FILE_INVALID and "truncated" in exc.value.message
    junk = tmp_path / "junk_info.pbz2"
    junk.write_bytes(b"BZh9" + bytes(range(256)) * 4)
    with pytest.raises(ObjnavError) as exc:
        import_info(junk, tmp_path / "out")
    assert _code(exc) == GibsonError.GIBSON_FILE_INVALID
    plain = tmp_path / "plain_info.pbz2"
    plain.write_bytes(pickle.dumps({"H": {}}))  # not compressed
    with pytest.raises(ObjnavError) as exc:
        import_info(plain, tmp_path / "out")
    assert _code(exc) == GibsonError.GIBSON_FILE_INVALID
    assert imported_houses(tmp_path / "out") == []


def test_decompression_bomb_is_capped(tmp_path: Path) -> None:
    path = _write(tmp_path / "big_info.pbz2", {"H": {0: _entry(shape=(200, 200))}})
    with pytest.raises(ObjnavError) as exc:
        load_bz2_pickle(path, max_bytes=100_000)
    assert _code(exc) == GibsonError.GIBSON_FILE_INVALID and "exceeds" in exc.value.message


@pytest.mark.parametrize(("channels", "word"), [(15, "missing"), (17, "extra")])
def test_missing_or_extra_channels(tmp_path: Path, channels: int, word: str) -> None:
    path = _write(tmp_path / "c_info.pbz2", {"Good": {0: _entry()}, "Bad": {0: _entry(channels)}})
    with pytest.raises(ObjnavError) as exc:
        import_info(path, tmp_path / "out")
    assert (
        _code(exc) == GibsonError.GIBSON_CHANNELS and word in exc.value.message and "Bad" in exc.value.message
    )
    assert imported_houses(tmp_path / "out") == []  # the good house was not written either


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ([1, 2], "expected a non-empty dict"),
        ({"H": {0: {"sem_map": np.zeros((16, 4, 4))}}}, "lacks"),
        ({"H": {0: {**_entry(), "origin": np.array([1.5, 2])}}}, "origin"),
        ({"H": {0: {**_entry(), "floor_height": float("nan")}}}, "floor_height"),
        ({"H": {"zero": _entry()}}, "floor index"),
        ({"../x": {0: _entry()}}, "not a plain name"),
        ({"H": {0: {**_entry(), "sem_map": np.zeros((16, 4, 4))}}}, "no navigable"),
        ({"H": {0: {**_entry(), "sem_map": np.full((16, 4, 4), 2.0)}}}, "outside 0..1"),
    ],
)
def test_bad_layouts_name_the_problem(tmp_path: Path, data: Any, needle: str) -> None:
    with pytest.raises(ObjnavError) as exc:
        read_info(_write(tmp_path / "b_info.pbz2", data))
    assert exc.value.status == 422 and needle in exc.value.message


def test_failed_reimport_keeps_the_previous_house(tmp_path: Path) -> None:
    out = tmp_path / "out"
    import_info(_write(tmp_path / "a_info.pbz2", {"Alpha": {0: _entry()}}), out)
    before = load_house(out, "Alpha").navigable_map.copy()
    changed = _entry()
    changed["sem_map"][0, 5, 7] = 1.0
    bad = _write(tmp_path / "b_info.pbz2", {"Alpha": {0: changed}, "Beta": {0: _entry(15)}})
    with pytest.raises(ObjnavError):
        import_info(bad, out)
    assert np.array_equal(load_house(out, "Alpha").navigable_map, before)
    assert imported_houses(out) == ["Alpha"]
    assert sorted(p.name for p in out.iterdir()) == [".import.lock", "Alpha", "imports.json"]


def test_unknown_house_and_floor(gibson_scene_dir: Path) -> None:
    with pytest.raises(ObjnavError) as exc:
        load_house(gibson_scene_dir, "Atlantis")
    assert (
        _code(exc) == SimError.UNKNOWN_SCENE
        and exc.value.status == 404
        and "Allensville" in exc.value.message
    )
    with pytest.raises(ObjnavError) as exc:
        load_house(gibson_scene_dir, "Allensville", 3)
    assert _code(exc) == SimError.UNKNOWN_SCENE and "no floor 3" in exc.value.message


def test_cli_imports_and_reports_typed_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = _write(tmp_path / "g_info.pbz2", {"Gamma": {0: _entry()}})
    with pytest.raises(SystemExit) as done:
        objnav_main(["sim", "import-gibson", str(good), "--out", str(tmp_path / "out")])
    assert done.value.code == 0
    assert json.loads(capsys.readouterr().out)["scenes"] == ["gibson:Gamma"]
    bad = _write(tmp_path / "e_info.pbz2", {"E": {0: {"sem_map": Evil()}}})
    with pytest.raises(SystemExit) as done:
        objnav_main(["sim", "import-gibson", str(bad), "--out", str(tmp_path / "out")])
    assert done.value.code == 2 and "GIBSON_FOREIGN_GLOBAL" in capsys.readouterr().err
    assert imported_houses(tmp_path / "out") == ["Gamma"]


def test_first_use_imports_the_data_folder_once(gibson_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "scenes"
    assert ensure_house(gibson_file.parent, out, "Cosmos").shape == (217, 371)
    stamp = (out / "Cosmos" / "house.json").stat().st_mtime_ns
    with pytest.raises(ObjnavError) as exc:
        ensure_house(gibson_file.parent, out, "Atlantis")
    assert _code(exc) == SimError.UNKNOWN_SCENE
    assert (out / "Cosmos" / "house.json").stat().st_mtime_ns == stamp  # the pickle was not read again
    with pytest.raises(ObjnavError) as exc:
        ensure_house(tmp_path / "empty", tmp_path / "none", "Cosmos")
    assert _code(exc) == SimError.UNKNOWN_SCENE and "OBJNAV_SIM_GIBSON_DATA" in exc.value.message
