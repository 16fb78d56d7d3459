"""The managed redis-server's password never appears on a command line (issue 20).

``objnav up`` used to start ``redis-server --requirepass <password>``: every user of the host
reads that in ``ps``. The password now goes through a 0600 config file in the run folder; the
pid file and ``objnav status`` show the URL without it.
"""

from __future__ import annotations

import json
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
import redis
from pydantic import ValidationError

from objnav import procman
from objnav.procman import REDIS, REDIS_CONFIG
from objnav.settings import StackSettings
from objnav.testing import free_port

pytestmark = pytest.mark.integration
PASSWORD = "s3cret-Pa55word-for-objnav"


@pytest.fixture
def managed(tmp_path: Path) -> Iterator[StackSettings]:
    stack = StackSettings(run_dir=tmp_path, redis_port=free_port(), redis_password=PASSWORD)
    procman.up(stack, names=())
    try:
        yield stack
    finally:
        procman.down(stack)


def test_the_password_is_not_on_the_command_line(managed: StackSettings) -> None:
    record = json.loads((managed.run_dir / f"{REDIS}.pid.json").read_text())
    cmdline = Path(f"/proc/{record['pid']}/cmdline").read_bytes()
    assert b"redis-server" in cmdline
    assert PASSWORD.encode() not in cmdline
    assert PASSWORD not in json.dumps(record)  # nor in the pid file (command, URL)


def test_the_password_is_in_a_file_only_its_owner_reads(managed: StackSettings) -> None:
    config = managed.run_dir / REDIS_CONFIG
    assert stat.S_IMODE(config.stat().st_mode) == 0o600
    assert f"requirepass {PASSWORD}" in config.read_text()


def test_redis_requires_the_password(managed: StackSettings) -> None:
    anonymous = redis.Redis(host="127.0.0.1", port=managed.redis_port)
    with pytest.raises(redis.AuthenticationError):
        anonymous.ping()
    assert redis.Redis.from_url(managed.managed_redis_url()).ping()


def test_status_shows_the_url_without_the_password(managed: StackSettings) -> None:
    row = next(r for r in procman.status(managed) if r.name == REDIS)
    assert row.ready and PASSWORD not in row.url and ":***@" in row.url


def test_a_config_file_from_an_earlier_run_is_made_private_again(tmp_path: Path) -> None:
    old = tmp_path / REDIS_CONFIG
    old.write_text("# an earlier file, readable by all\n")
    old.chmod(0o644)
    stack = StackSettings(run_dir=tmp_path, redis_port=free_port(), redis_password=PASSWORD)
    procman.up(stack, names=())
    try:
        assert stat.S_IMODE(old.stat().st_mode) == 0o600
    finally:
        procman.down(stack)


def test_a_password_redis_conf_cannot_hold_is_refused_by_the_settings() -> None:
    with pytest.raises(ValidationError):
        StackSettings(redis_password="two words")


def test_the_url_carries_any_other_password_quoted() -> None:
    stack = StackSettings(redis_password="p@ss/w:rd#1", redis_port=6400)
    assert redis.connection.parse_url(stack.managed_redis_url())["password"] == "p@ss/w:rd#1"
