"""Settings: one pydantic-settings class per service, each with its own env prefix.

Nothing else in the code base reads ``os.environ``. Services receive their
settings through ``create_app(settings)`` and a cached dependency that tests
override; nothing is built at import time.
"""

from __future__ import annotations

import ipaddress
from enum import StrEnum
from pathlib import Path
from typing import ClassVar
from urllib.parse import quote

from pydantic import AliasChoices, Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DEFAULT_REDIS_URL = "redis://127.0.0.1:6390/0"
"""The redis-server that ``objnav up`` starts (a port away from a system Redis on 6379)."""

MEBIBYTE = 1024 * 1024
API_TOKEN_ENV = "OBJNAV_API_TOKEN"
MIN_TOKEN_CHARS = 16


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 and 'localhost'; any other address or name is reachable from elsewhere."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


DAY_S = 24 * 3600


class ServiceName(StrEnum):
    SIM = "sim"
    MAPPER = "mapper"
    DETECTOR = "detector"
    SCORER = "scorer"
    PLANNER = "planner"
    ORCHESTRATOR = "orchestrator"


DEFAULT_PORTS: dict[ServiceName, int] = {
    ServiceName.ORCHESTRATOR: 8100,
    ServiceName.SIM: 8101,
    ServiceName.MAPPER: 8102,
    ServiceName.DETECTOR: 8103,
    ServiceName.SCORER: 8104,
    ServiceName.PLANNER: 8105,
}


DEFAULT_MAX_JSON_VALUES = 50_000
"""A planner goal of 10,000 cells is 30,000; at 80 bytes a value, 50,000 values cost 4 MB parsed."""


class ServiceSettings(BaseSettings):
    """Fields every service has. Subclasses set ``service`` and their env prefix."""

    service: ClassVar[ServiceName]
    model_config = SettingsConfigDict(populate_by_name=True)

    host: str = Field("127.0.0.1", description="Interface to bind; 0.0.0.0 in containers.")
    port: int = Field(0, ge=0, le=65535, description="TCP port (0: the service's default).")
    redis_url: str = Field(DEFAULT_REDIS_URL, description="Redis holding the shared episode state.")
    log_level: str = Field("info", pattern="^(critical|error|warning|info|debug)$")
    max_body_bytes: int = Field(8 * MEBIBYTE, gt=0, description="Largest request body accepted.")
    max_json_body_bytes: int = Field(
        4 * MEBIBYTE, gt=0, description="Largest JSON request body (at most max_body_bytes applies too)."
    )
    max_json_values: int = Field(
        DEFAULT_MAX_JSON_VALUES,
        gt=0,
        description="Most values (objects, arrays, items, members) in a JSON body, bounded on its raw "
        "bytes before parsing (parsed JSON costs 35-80 bytes of memory per value).",
    )
    max_array_bytes: int = Field(
        24 * MEBIBYTE,
        gt=0,
        description="Largest decoded array in a request body (checked on its header, before decoding).",
    )
    episode_ttl_s: int = Field(DAY_S, gt=0, description="Time-to-live of episode keys in Redis.")
    malloc_mmap_threshold_mib: int = Field(
        32,
        ge=0,
        le=32,
        description="glibc malloc: blocks under this come from the heap, not fresh pages (0: glibc's "
        "adaptive default); with malloc_trim_threshold_mib, a request's frames and maps reuse the last "
        "request's memory (README, Configuration).",
    )
    malloc_trim_threshold_mib: int = Field(
        64, ge=0, description="glibc malloc: free memory kept at the top of a heap (0: glibc's default)."
    )
    redis_timeout_s: float = Field(2.0, gt=0, description="Socket timeout for Redis commands.")
    api_token: SecretStr | None = Field(
        None,
        validation_alias=AliasChoices(API_TOKEN_ENV, "api_token"),
        description="Shared token (OBJNAV_API_TOKEN, the same for every service): every route but "
        "/healthz and /readyz needs 'Authorization: Bearer <token>'; required off loopback.",
    )

    @model_validator(mode="after")
    def _token_off_loopback(self) -> ServiceSettings:
        if self.api_token is None and not is_loopback(self.host):
            raise ValueError(f"binding {self.host} (not loopback) needs a token: set {API_TOKEN_ENV}")
        if self.api_token is not None and len(self.api_token.get_secret_value()) < MIN_TOKEN_CHARS:
            raise ValueError(f"{API_TOKEN_ENV} must have at least {MIN_TOKEN_CHARS} characters")
        return self

    def resolved_port(self) -> int:
        return self.port or DEFAULT_PORTS[self.service]

    @classmethod
    def env_prefix(cls) -> str:
        return str(cls.model_config.get("env_prefix", ""))


class StackSettings(BaseSettings):
    """Settings of ``objnav up/down/status`` (the local process manager)."""

    model_config = SettingsConfigDict(env_prefix="OBJNAV_", extra="ignore")

    run_dir: Path = Field(Path(".objnav/run"), description="Pid files, logs and Redis data.")
    redis_url: str | None = Field(
        None, description="Use this Redis instead of starting one (unset: start redis-server)."
    )
    redis_port: int = Field(6390, ge=1, le=65535, description="Port of the managed redis-server.")
    redis_password: SecretStr | None = Field(
        None,
        description="Password of the managed redis-server (requirepass, in a 0600 config file in the "
        "run folder, never on its command line), in the services' URLs.",
    )
    redis_server_bin: str = Field("redis-server", description="redis-server executable.")
    ready_timeout_s: float = Field(120.0, gt=0, description="How long `up` waits per service.")

    @field_validator("redis_password")
    @classmethod
    def _config_file_safe(cls, password: SecretStr | None) -> SecretStr | None:
        if password is not None and any(c.isspace() or c in "\"'\\" for c in password.get_secret_value()):
            raise ValueError("must not contain spaces, quotes or backslashes (redis.conf syntax)")
        return password

    def managed_redis_url(self) -> str:
        """The URL of the Redis in use: ``redis_url``, else the managed one (with its password)."""
        if self.redis_url:
            return self.redis_url
        password = self.redis_password.get_secret_value() if self.redis_password else None
        auth = f":{quote(password, safe='')}@" if password else ""
        return f"redis://{auth}127.0.0.1:{self.redis_port}/0"
