"""One way to run a module in a child Python: success, a failing child, a missing product."""

from __future__ import annotations

from pathlib import Path

import pytest

from objnav.child import run_module


def test_a_child_that_writes_its_output_succeeds(tmp_path: Path) -> None:
    source, out = tmp_path / "in.json", tmp_path / "out.json"
    source.write_text('{"a": 1}')
    run_module("json.tool", [source, out], what="formatting", timeout_s=60, produced=out.is_file)
    assert out.read_text().startswith("{")


def test_a_failing_child_raises_the_asked_error_with_its_last_output(tmp_path: Path) -> None:
    missing = tmp_path / "missing.json"
    with pytest.raises(OSError, match=r"formatting failed \(exit [1-9]\d*\): .*missing\.json"):
        run_module(
            "json.tool", [missing], what="formatting", timeout_s=60, produced=lambda: True, error=OSError
        )


def test_a_child_that_leaves_no_product_fails(tmp_path: Path) -> None:
    source = tmp_path / "in.json"
    source.write_text("[]")
    with pytest.raises(RuntimeError, match=r"formatting failed \(exit 0\)"):
        run_module("json.tool", [source], what="formatting", timeout_s=60, produced=lambda: False)
