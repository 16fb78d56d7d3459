"""HTTP client of the detector service."""

from __future__ import annotations

from objnav.clients.base import ServiceClient
from objnav.contracts.detector import (
    DetectBatchRequest,
    DetectBatchResponse,
    DetectRequest,
    DetectResponse,
)


class DetectorClient(ServiceClient):
    service = "detector"

    def detect(self, frame_key: str) -> DetectResponse:
        return self.post_model("/v1/detect", DetectRequest(frame_key=frame_key), DetectResponse)

    def detect_batch(self, frame_keys: list[str]) -> list[DetectResponse]:
        body = DetectBatchRequest(frame_keys=frame_keys)
        return self.post_model("/v1/detect/batch", body, DetectBatchResponse).results

    def detect_image(self, image: bytes, content_type: str = "image/png") -> DetectResponse:
        response = self.request("POST", "/v1/detect", content=image, headers={"content-type": content_type})
        return DetectResponse.model_validate_json(response.content)
