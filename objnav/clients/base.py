"""What every HTTP client shares: error decoding, readiness, array bodies."""

from __future__ import annotations

from typing import Any, TypeVar

import httpx
import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, SecretStr

from objnav.encoding import ARRAY_MEDIA_TYPE, decode_array, encode_array
from objnav.errors import CommonError, ObjnavError, UpstreamUnavailableError

M = TypeVar("M", bound=BaseModel)


def auth_headers(token: SecretStr | str | None) -> dict[str, str]:
    """The header every client sends when the services share a token (``OBJNAV_API_TOKEN``):
    pass it as ``httpx.Client(headers=auth_headers(settings.api_token))``."""
    if token is None:
        return {}
    value = token.get_secret_value() if isinstance(token, SecretStr) else token
    return {"authorization": f"Bearer {value}"}


class ServiceClient:
    """Base of the per-service clients. ``http`` carries the base URL and timeouts."""

    service = "service"

    def __init__(self, http: httpx.Client) -> None:
        self.http = http

    # -- transport -----------------------------------------------------------
    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.TimeoutException as exc:
            raise UpstreamUnavailableError(self.service, f"timed out ({type(exc).__name__})") from None
        except httpx.TransportError as exc:
            raise UpstreamUnavailableError(self.service, f"{type(exc).__name__}: {exc}") from None
        if response.status_code >= 400:
            raise self._error(response)
        return response

    def _error(self, response: httpx.Response) -> ObjnavError:
        try:
            body = response.json()["error"]
            return ObjnavError(body["code"], body["message"], **(body.get("details") or {}))
        except (ValueError, KeyError, TypeError):
            code = CommonError.UPSTREAM_UNAVAILABLE if response.status_code >= 500 else CommonError.INTERNAL
            return ObjnavError(code, f"{self.service}: HTTP {response.status_code}: {response.text[:200]}")

    def get_model(self, path: str, model: type[M], **kwargs: Any) -> M:
        return model.model_validate_json(self.request("GET", path, **kwargs).content)

    def post_model(self, path: str, body: BaseModel | None, model: type[M], **kwargs: Any) -> M:
        if body is not None:
            kwargs["content"] = body.model_dump_json()
            kwargs["headers"] = {"content-type": "application/json", **kwargs.get("headers", {})}
        return model.model_validate_json(self.request("POST", path, **kwargs).content)

    def put_array(self, path: str, array: npt.NDArray[np.generic], model: type[M]) -> M:
        response = self.request(
            "PUT", path, content=encode_array(array), headers={"content-type": ARRAY_MEDIA_TYPE}
        )
        return model.model_validate_json(response.content)

    def get_array(self, path: str) -> npt.NDArray[np.generic]:
        return decode_array(self.request("GET", path).content, name=path)

    # -- ops -----------------------------------------------------------------
    def healthy(self) -> bool:
        try:
            return self.http.get("/healthz").status_code == 200
        except httpx.HTTPError:
            return False

    def readiness(self) -> dict[str, Any]:
        """The ``/readyz`` body (503 included); raises only if the service is unreachable."""
        try:
            response = self.http.get("/readyz")
        except httpx.HTTPError as exc:
            raise UpstreamUnavailableError(self.service, f"{type(exc).__name__}: {exc}") from None
        body: dict[str, Any] = response.json()
        return body
