"""The one formatting of validation errors and the one way commands report typed errors."""

from __future__ import annotations

import pytest
from pydantic import BaseModel, Field, ValidationError

from objnav.cli_errors import EXIT_REFUSED, refused
from objnav.errors import CommonError, ObjnavError, first_validation_problem, validation_details


class _Inner(BaseModel):
    count: int = Field(ge=0)


class _Outer(BaseModel):
    inner: _Inner


def _error(value: object, model: type[BaseModel] = _Outer) -> ValidationError:
    with pytest.raises(ValidationError) as info:
        model.model_validate(value)
    return info.value


def test_the_first_problem_names_its_field_path() -> None:
    exc = _error({"inner": {"count": -1}})
    assert first_validation_problem(exc) == "inner.count: Input should be greater than or equal to 0"
    assert validation_details(exc)[0]["loc"] == ["inner", "count"]


def test_a_problem_of_the_whole_value_is_named_as_asked() -> None:
    exc = _error("not an object")
    assert first_validation_problem(exc).startswith("value: ")
    assert first_validation_problem(exc, "body").startswith("body: ")
    assert first_validation_problem(exc, None) == validation_details(exc)[0]["msg"]


def test_a_typed_error_is_one_line_on_stderr_and_exit_status_2(capsys: pytest.CaptureFixture[str]) -> None:
    code = refused("objnav thing", ObjnavError(CommonError.VALIDATION_ERROR, "seed: bad"))
    assert code == EXIT_REFUSED == 2
    assert capsys.readouterr().err == "objnav thing: VALIDATION_ERROR: seed: bad\n"
