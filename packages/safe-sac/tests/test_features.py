"""Goal-frame input features: frame invariance, known values, config/checkpoint round trips, errors."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import random_batch

from safe_sac import SAC, EnvDims, GoalFrameFeatures, GoalFrameSpec, SACConfig, SACLag, SACLagConfig
from safe_sac.cpo import CPO
from safe_sac.cpo_config import CPOConfig
from safe_sac.rollout import Rollout

# two layouts of a 6-entry state: (pad, x, y, θ/π, pad, pad) and (x, y, cos θ, sin θ, pad, pad)
ANGLE = GoalFrameSpec(xy=(1, 2), heading=(3,), heading_scale=math.pi, relative_heading=True)
SINCOS = GoalFrameSpec(xy=(0, 1), heading=(2, 3), relative_heading=True)


def encode(spec: GoalFrameSpec, x: float, y: float, theta: float) -> list[float]:
    if spec.heading == (3,):
        wrapped = (theta + math.pi) % (2 * math.pi) - math.pi
        return [0.3, x, y, wrapped / math.pi, -0.2, 0.7]
    return [x, y, math.cos(theta), math.sin(theta), -0.2, 0.7]


def features(spec: GoalFrameSpec, s: list[float], g: list[float]) -> torch.Tensor:
    x = torch.tensor([s + g], dtype=torch.float64)
    out = GoalFrameFeatures(spec, 6)(x)
    torch.testing.assert_close(out[:, :12], x)  # the input passes through unchanged
    return out[0, 12:]


coord = st.floats(-5.0, 5.0)
angle = st.floats(-math.pi, math.pi)


@given(
    spec=st.sampled_from([ANGLE, SINCOS]),
    s=st.tuples(coord, coord, angle),
    g=st.tuples(coord, coord, angle),
    move=st.tuples(angle, coord, coord),
)
def test_features_do_not_depend_on_the_world_frame(spec, s, g, move) -> None:  # type: ignore[no-untyped-def]
    """Rotating and translating the world moves the agent and the goal together: the goal's
    offset in the agent's frame, its distance and the relative heading stay the same."""
    phi, tx, ty = move

    def moved(p: tuple[float, float, float]) -> list[float]:
        x = math.cos(phi) * p[0] - math.sin(phi) * p[1] + tx
        y = math.sin(phi) * p[0] + math.cos(phi) * p[1] + ty
        return encode(spec, x, y, p[2] + phi)

    before = features(spec, encode(spec, *s), encode(spec, *g))
    after = features(spec, moved(s), moved(g))
    frame_free = [0, 1, 2, -2, -1]  # fx, fy, distance, cos and sin of θ_g − θ
    torch.testing.assert_close(after[frame_free], before[frame_free], atol=1e-9, rtol=1e-9)
    assert before[2] == pytest.approx(math.hypot(g[0] - s[0], g[1] - s[1]), abs=2e-6)


@pytest.mark.parametrize("spec", [ANGLE, SINCOS])
def test_known_values(spec: GoalFrameSpec) -> None:
    agent = encode(spec, 1.0, 1.0, math.pi / 2)  # at (1, 1) facing +y
    ahead = features(spec, agent, encode(spec, 1.0, 3.0, math.pi))
    torch.testing.assert_close(ahead[:3], torch.tensor([2.0, 0.0, 2.0], dtype=torch.float64))
    left = features(spec, agent, encode(spec, 0.0, 1.0, math.pi / 2))  # -x is the agent's left
    torch.testing.assert_close(left[:3], torch.tensor([0.0, 1.0, 1.0], dtype=torch.float64))
    # relative heading π/2 (ahead) and 0 (left): (cos, sin) are the last two features
    torch.testing.assert_close(ahead[-2:], torch.tensor([0.0, 1.0], dtype=torch.float64))
    torch.testing.assert_close(left[-2:], torch.tensor([1.0, 0.0], dtype=torch.float64))
    if spec is ANGLE:  # the agent's own heading as (cos, sin): no ±π jump
        torch.testing.assert_close(ahead[3:5], torch.tensor([0.0, 1.0], dtype=torch.float64))


def test_no_heading_keeps_the_world_frame_and_scales() -> None:
    spec = GoalFrameSpec(xy=(0, 1), offset_scale=2.0)
    assert spec.extra_dim == 3
    out = features(spec, [1.0, 1.0, 0, 0, 0, 0], [4.0, 5.0, 9, 9, 9, 9])
    torch.testing.assert_close(out, torch.tensor([6.0, 8.0, 10.0], dtype=torch.float64))


def test_axis_ratio_brings_both_axes_to_one_unit_before_the_rotation() -> None:
    # y stored in units twice as long as x's (a world twice as tall, normalized per axis)
    spec = GoalFrameSpec(xy=(0, 1), heading=(2,), axis_ratio=(1.0, 2.0))
    facing_y = [0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0]
    goal = [1.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # 1 along x, 1 stored (= 2 real) along y
    expected = torch.tensor([2.0, -1.0, math.sqrt(5.0)], dtype=torch.float64)
    torch.testing.assert_close(features(spec, facing_y, goal)[:3], expected)
    plain = GoalFrameSpec(xy=(0, 1), heading=(2,))
    assert GoalFrameSpec.from_json(spec.to_json()) == spec
    legacy = {k: v for k, v in plain.to_json().items() if k != "axis_ratio"}  # older checkpoints
    assert GoalFrameSpec.from_json(legacy) == plain


def test_gradient_is_finite_at_the_goal() -> None:
    x = torch.tensor([encode(SINCOS, 1.0, 2.0, 0.4) * 2], requires_grad=True)
    GoalFrameFeatures(SINCOS, 6)(x).sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"xy": (0,)}, "xy must be two indices"),
        ({"xy": (0, -1)}, "xy must be two indices"),
        ({"xy": (0, 1), "heading": (2, 3, 4)}, "heading must be"),
        ({"xy": (0, 1), "relative_heading": True}, "relative_heading needs a heading"),
        ({"xy": (0, 1), "heading_scale": 0.0}, "heading_scale must be finite and > 0"),
        ({"xy": (0, 1), "offset_scale": math.nan}, "offset_scale must be finite and > 0"),
        ({"xy": (0, 1), "axis_ratio": (1.0, 0.0)}, "axis_ratio must be two finite values > 0"),
        ({"xy": (0, 1), "axis_ratio": (1.0,)}, "axis_ratio must be two finite values > 0"),
    ],
)
def test_bad_specs_fail_clearly(kwargs: dict, match: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError, match=match):
        GoalFrameSpec(**kwargs)


def test_spec_must_fit_the_dims() -> None:
    with pytest.raises(ValueError, match="heading index 3 is outside the state vector of 3"):
        SAC(EnvDims(3, 3, 2), SACConfig(hidden_sizes=(8,), goal_frame=SINCOS))
    with pytest.raises(ValueError, match=r"goal_dim == obs_dim"):
        SAC(EnvDims(6, 2, 2), SACConfig(hidden_sizes=(8,), goal_frame=SINCOS))
    with pytest.raises(ValueError, match="goal_frame must be a GoalFrameSpec"):
        SACConfig(goal_frame={"xy": [0, 1]})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"unknown GoalFrameSpec field\(s\) \['z'\]"):
        SACConfig.from_json({"goal_frame": {"xy": [0, 1], "z": 1}})


def _check_round_trip(tmp_path: Path, learner: Any, plain: Any) -> None:
    """``learner`` (with goal-frame features) saves and loads to the same config and actions;
    its weights do not fit ``plain``, the same learner without the features."""
    learner.save(tmp_path / "ckpt")
    loaded = type(learner).load(tmp_path / "ckpt")
    assert loaded.config == learner.config
    obs = np.random.default_rng(0).normal(size=(5, 6)).astype(np.float32)
    goal = np.random.default_rng(1).normal(size=(5, 6)).astype(np.float32)
    np.testing.assert_array_equal(learner.act(obs, goal, True), loaded.act(obs, goal, True))
    with pytest.raises(ValueError, match="shape"):
        plain.load_state_dict(*learner.state_dict())


@pytest.mark.parametrize("cls", [SAC, SACLag])
def test_learner_with_features_round_trips(tmp_path: Path, cls: type[SAC]) -> None:
    cfg_cls = SACConfig if cls is SAC else SACLagConfig
    cfg = cfg_cls(hidden_sizes=(8,), goal_frame=ANGLE)
    assert cfg_cls.from_json(cfg.to_json()) == cfg
    learner = cls(EnvDims(6, 6, 2), cfg, seed=3)
    assert learner.nets.actor.net.weights[0].shape[0] == 12 + ANGLE.extra_dim
    for i in range(3):
        learner.on_env_steps(1000 * (i + 1))
        learner.update(random_batch(16, 6, 6, 2, seed=i))
    _check_round_trip(tmp_path, learner, cls(EnvDims(6, 6, 2), cfg_cls(hidden_sizes=(8,)), seed=3))


def test_cpo_with_features_normalises_them_and_round_trips(tmp_path: Path) -> None:
    cfg = CPOConfig(hidden_sizes=(8,), goal_frame=ANGLE, critic_epochs=1)
    assert CPOConfig.from_json(cfg.to_json()) == cfg
    learner = CPO(EnvDims(6, 6, 2), cfg, seed=3)
    width = 12 + ANGLE.extra_dim
    assert learner.policy.mean.weights[0].shape[0] == width
    assert learner.normalizer.mean.shape == (width,)
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(64, 12, generator=gen)
    with torch.no_grad():
        a = learner.sample(x)
        logp = learner.log_prob(x, a)
    adv = torch.randn(64, generator=gen)
    batch = Rollout(x, a, logp, adv, adv - adv.mean(), torch.zeros(64), torch.zeros(64), 0.0, 1)
    learner.update(batch)
    # the normaliser folded in the features of the epoch's inputs, not the raw inputs alone
    expected = GoalFrameFeatures(ANGLE, 6)(x).to(torch.float64).mean(0)
    torch.testing.assert_close(learner.normalizer.mean, expected)
    _check_round_trip(
        tmp_path, learner, CPO(EnvDims(6, 6, 2), CPOConfig(hidden_sizes=(8,)), seed=3)
    )
    with pytest.raises(ValueError, match=r"goal_dim == obs_dim"):
        CPO(EnvDims(6, 2, 2), cfg)
    with pytest.raises(ValueError, match="goal_frame must be a GoalFrameSpec"):
        CPOConfig(goal_frame={"xy": [0, 1]})  # type: ignore[arg-type]
