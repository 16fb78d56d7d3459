"""The edge's JSON value bound is never below the number of values the parser builds."""

from __future__ import annotations

import json
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from objnav.service.limits import json_values_bound

SCALARS = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8)
JSON = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=6), inner, max_size=6),
    max_leaves=60,
)


def values_in(value: Any) -> int:
    """What json.loads builds: the value, its items, and each member's key and value."""
    if isinstance(value, list):
        return 1 + sum(values_in(item) for item in value)
    if isinstance(value, dict):
        return 1 + sum(1 + values_in(item) for item in value.values())
    return 1


@settings(max_examples=300, deadline=None)
@given(JSON, st.booleans())
def test_the_bound_is_never_below_the_values_parsed(value: Any, compact: bool) -> None:
    text = json.dumps(value, separators=(",", ":") if compact else None)
    assert json_values_bound(text.encode()) >= values_in(json.loads(text))


def test_the_bound_is_tight_on_flat_lists_of_pairs() -> None:
    body = json.dumps([[80, 90]] * 1000).encode()
    assert values_in(json.loads(body)) == 3001  # the list, 1,000 pairs, 2,000 numbers
    assert json_values_bound(body) == 3001  # 1 + 1,001 brackets + 1,000 inner and 999 outer commas
