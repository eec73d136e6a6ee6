"""safenav_core.safe_json: the JSON boundary of every file SafeNav reads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from safenav_core import safe_json


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[" * 100_000 + "]" * 100_000, "nested deeper than 32"),
        ("[" * 40 + "]" * 40, "nested deeper than 32"),
        ("1" * 5000, "not valid JSON"),
        ("{", "not valid JSON"),
    ],
)
def test_hostile_text_is_a_clear_error(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        safe_json.loads(text, "f.json")


def test_limits_accept_what_the_shipped_files_need(tmp_path: Path) -> None:
    doc = {"a": [[[[1.5, 2]]]], "b": None}
    path = tmp_path / "x.json"
    path.write_text(json.dumps(doc))
    assert safe_json.load(path) == doc
    with pytest.raises(ValueError, match="x.json.*cannot be read"):
        safe_json.load(tmp_path / "x.json" / "nope")


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (10**400, "must be a finite number, got an integer of"),
        (float("inf"), "must be finite, got inf"),
        (True, "must be a number"),
        ("1", "must be a number"),
        ([1], "must be a number"),
        (5.0, r"must be in \[0, 1\], got 5.0"),
    ],
    ids=["huge-int", "inf", "bool", "str", "list", "range"],
)
def test_number_names_the_field_and_the_value(value: object, message: str) -> None:
    with pytest.raises(ValueError, match=f"field.x {message}"):
        safe_json.number(value, "field.x", lo=0.0, hi=1.0)


@given(st.integers() | st.floats() | st.booleans() | st.text(max_size=3) | st.none())
def test_integer_is_an_int_in_range_or_a_clear_error(value: object) -> None:
    in_range = (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and value == value  # not NaN
        and -5 <= value <= 5
        and float(value).is_integer()
    )
    if in_range:
        out = safe_json.integer(value, "n", lo=-5, hi=5)
        assert type(out) is int and out == value
    else:
        with pytest.raises(ValueError, match="^n must be an integer"):
            safe_json.integer(value, "n", lo=-5, hi=5)
