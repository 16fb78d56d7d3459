"""Which device and dtype the scorer's models run in, when the settings say ``auto``."""

from __future__ import annotations

import pytest
import torch

from objnav.devices import resolve_device
from services.scorer.models import Models, resolve_dtype
from services.scorer.settings import ScorerSettings


def test_explicit_settings_are_kept() -> None:
    assert resolve_device("cpu") == "cpu"
    assert resolve_device("cuda:1") == "cuda:1"
    assert resolve_dtype("float32", "cpu") == "float32"
    assert resolve_dtype("bfloat16", "cpu") == "bfloat16"


def test_auto_device_is_cpu_without_a_gpu(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == "cuda:0"


def test_auto_dtype_is_bfloat16_only_where_the_cpu_has_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: False)
    assert resolve_dtype("auto", "cpu") == "float32"
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: True)
    assert resolve_dtype("auto", "cpu") == "bfloat16"
    assert resolve_dtype("auto", "mps") == "float32"


def test_model_id_names_the_resolved_dtype() -> None:
    models = Models(ScorerSettings(dtype="auto", device="cpu", runtime="torch"))
    assert models.model_id == f"{ScorerSettings().model}@{resolve_dtype('auto', 'cpu')}"


def test_model_id_on_onnx_names_the_precision() -> None:
    models = Models(ScorerSettings(device="cpu", runtime="onnx", onnx_precision="int8-weights"))
    assert models.model_id == f"{ScorerSettings().model}@int8-weights"
    assert models.info()["runtime"] == "onnx"
    assert models.info()["device"] == "cpu"


def test_bad_device_is_refused() -> None:
    with pytest.raises(ValueError):
        ScorerSettings(device="gpu0")
