import dataclasses
import json
import math

import pytest
from hypothesis import given
from subgoals_strategies import configs

from subgoals import (
    TEMPERATURE_RIS,
    TEMPERATURE_SPEIS_POLAMP,
    TEMPERATURE_SPEIS_SAFETY_GYM,
    SubgoalConfig,
)


def test_defaults_are_the_speis_safety_gym_setting() -> None:
    config = SubgoalConfig()
    assert config == SubgoalConfig.speis_safety_gym()
    assert config.hidden_sizes == (256, 256)
    assert config.learning_rate == 1e-4
    assert config.temperature == 0.05
    assert (config.v_clip_min, config.v_clip_max) == (-150.0, 0.0)
    assert (config.log_scale_min, config.log_scale_max) == (-20.0, 2.0)
    assert config.baseline == "mean"


@pytest.mark.parametrize(
    ("preset", "temperature", "v_clip_min"),
    [
        (SubgoalConfig.speis_safety_gym, 0.05, -150.0),
        (SubgoalConfig.speis_polamp, 0.29, -150.0),
        (SubgoalConfig.ris, 0.1, -100.0),
    ],
)
def test_presets_carry_their_sources_values(preset, temperature, v_clip_min) -> None:  # type: ignore[no-untyped-def]
    config = preset()
    assert config.temperature == temperature
    assert config.v_clip_min == v_clip_min
    assert config.learning_rate == 1e-4
    assert preset(hidden_sizes=(64, 64)).hidden_sizes == (64, 64)
    assert preset(temperature=0.3).temperature == 0.3


def test_temperature_constants() -> None:
    assert (TEMPERATURE_SPEIS_SAFETY_GYM, TEMPERATURE_SPEIS_POLAMP, TEMPERATURE_RIS) == (
        0.05,
        0.29,
        0.1,
    )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("hidden_sizes", ()),
        ("hidden_sizes", (256, 0)),
        ("hidden_sizes", (256, 2.5)),
        ("hidden_sizes", (True,)),
        ("learning_rate", 0.0),
        ("learning_rate", -1e-4),
        ("learning_rate", math.nan),
        ("learning_rate", math.inf),
        ("adam_betas", (0.9,)),
        ("adam_betas", (0.9, 1.0)),
        ("adam_eps", 0.0),
        ("temperature", 0.0),
        ("temperature", -0.05),
        ("temperature", math.nan),
        ("v_clip_min", math.nan),
        ("v_clip_min", 0.0),
        ("v_clip_min", 10.0),
        ("v_clip_max", 1.0),
        ("v_clip_max", -math.inf),
        ("log_scale_min", 2.0),
        ("log_scale_max", -20.0),
        ("log_scale_max", math.inf),
        ("baseline", "median"),
        ("baseline_samples", 0),
        ("baseline_samples", 2.0),
        ("loss_reduction", "max"),
        ("max_grad_norm", 0.0),
        ("max_grad_norm", math.nan),
    ],
)
def test_bad_fields_are_rejected_by_name(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        SubgoalConfig(**{field: value})  # type: ignore[arg-type]


def test_config_is_frozen() -> None:
    config = SubgoalConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.temperature = 1.0  # type: ignore[misc]


def test_lists_become_tuples() -> None:
    config = SubgoalConfig(hidden_sizes=[32, 32], adam_betas=[0.5, 0.9])  # type: ignore[arg-type]
    assert config.hidden_sizes == (32, 32)
    assert config.adam_betas == (0.5, 0.9)
    hash(config)  # a frozen config of tuples is hashable


@given(configs())
def test_json_round_trip(config: SubgoalConfig) -> None:
    assert SubgoalConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config


def test_from_dict_rejects_unknown_keys() -> None:
    with pytest.raises(ValueError, match="tempreature"):
        SubgoalConfig.from_dict({"tempreature": 0.1})
    with pytest.raises(ValueError, match="hidden_sizes"):
        SubgoalConfig.from_dict({"hidden_sizes": 256})
