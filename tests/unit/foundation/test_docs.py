"""The README and the service docs stay true to the code: every setting is documented, every
service has a doc, and the README's two set-up commands exist and are what CI runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from objnav.registry import SERVICES

ROOT = Path(__file__).resolve().parents[3]
README = (ROOT / "README.md").read_text()


@pytest.mark.parametrize("name", [n.value for n in SERVICES])
def test_every_setting_is_documented(name: str) -> None:
    cls = SERVICES[name].settings_class()  # type: ignore[index]
    prefix = cls.env_prefix()
    text = README + (ROOT / "docs" / f"{name}.md").read_text()
    missing = [
        f for f in cls.model_fields if f"{prefix}{f.upper()}" not in text and f"`{f.upper()}`" not in text
    ]
    assert not missing, f"undocumented {name} settings: {[prefix + f.upper() for f in missing]}"


def test_the_two_commands_exist_and_ci_runs_the_test_command() -> None:
    assert "bash scripts/run.sh" in README and "bash scripts/test.sh" in README
    assert (ROOT / "scripts" / "run.sh").exists() and (ROOT / "scripts" / "test.sh").exists()
    assert "bash scripts/test.sh" in (ROOT / ".ci" / "run").read_text()


def test_every_service_doc_is_linked_from_the_readme() -> None:
    for name in SERVICES:
        assert f"docs/{name.value}.md" in README
