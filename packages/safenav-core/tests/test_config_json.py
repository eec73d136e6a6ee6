"""safenav_core.config_json: dataclass configs to JSON and back."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest
from hypothesis import given
from hypothesis import strategies as st
from safenav_core import config_from_json, config_to_json


@dataclass(frozen=True)
class Inner:
    width: int = 3
    names: tuple[str, ...] = ("a",)


@dataclass(frozen=True)
class Outer:
    lr: float = 1e-3
    sizes: tuple[int, ...] = (64, 64)
    inner: Inner | None = None
    label: str = "x"

    def __post_init__(self) -> None:
        if self.lr <= 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")


configs = st.builds(
    Outer,
    lr=st.floats(min_value=1e-9, max_value=1e3),
    sizes=st.lists(st.integers(1, 4096), max_size=4).map(tuple),
    inner=st.none() | st.builds(Inner, st.integers(), st.lists(st.text(max_size=5)).map(tuple)),
    label=st.text(max_size=10),
)


@given(configs)
def test_round_trip_through_json_text(config: Outer) -> None:
    text = json.dumps(config_to_json(config))
    assert config_from_json(Outer, json.loads(text)) == config


def test_lists_become_tuples_and_nested_configs_are_rebuilt() -> None:
    back = config_from_json(Outer, {"sizes": [1, 2], "inner": {"width": 5, "names": ["p"]}})
    assert back.sizes == (1, 2)
    assert back.inner == Inner(5, ("p",))


def test_unknown_field_names_class_and_field() -> None:
    with pytest.raises(ValueError, match=r"unknown Outer field\(s\) \['lrr'\]"):
        config_from_json(Outer, {"lrr": 1.0})


def test_values_are_checked_by_the_config_itself() -> None:
    with pytest.raises(ValueError, match="lr must be > 0, got -1.0"):
        config_from_json(Outer, {"lr": -1.0})


def test_bad_input_types() -> None:
    with pytest.raises(ValueError, match="must be an object"):
        config_from_json(Outer, [1, 2])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="dataclass instance"):
        config_to_json(Outer)
