"""No function in ``services/`` or ``objnav/`` is longer than a screen (80 lines), except the
argument set-up of a command line (``register`` / ``build_parser`` in a ``cli`` module)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
MAX_FUNCTION_LINES = 80
CLI_SETUP = {"register", "build_parser"}


def _is_cli_setup(path: Path, name: str) -> bool:
    return (path.stem == "cli" or path.stem.endswith("_cli")) and name in CLI_SETUP


def long_functions(root: Path, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``'<path>:<line> <name> (<n> lines)'`` of every function under ``root`` over ``limit``
    lines (decorators not counted, docstrings and comments counted)."""
    found = []
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            lines = (node.end_lineno or node.lineno) - node.lineno + 1
            if lines > limit and not _is_cli_setup(path, node.name):
                found.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({lines} lines)")
    return found


def test_no_function_over_80_lines_in_services_or_objnav() -> None:
    assert long_functions(ROOT / "services") + long_functions(ROOT / "objnav") == []


def test_the_checker_finds_a_long_function(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (tmp_path / "long.py").write_text(f"def long():\n{body}\n\n\ndef short():\n    return 1\n")
    (tmp_path / "cli.py").write_text(f"def register():\n{body}\n")  # argument set-up: allowed
    found = long_functions(tmp_path)
    assert found == ["long.py:1 long (81 lines)"]
