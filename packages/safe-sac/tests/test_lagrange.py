"""The Lagrange multiplier object and both SAC-Lag update rules."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import random_batch

from safe_sac import (
    EnvDims,
    Lagrange,
    LagrangeConstraint,
    PIDLagrange,
    SACLag,
    SACLagConfig,
    per_step_cost_limit,
)


def test_per_step_limit_formula() -> None:
    # authors' setting: d = 3, γ = 0.99, T = 1000
    assert per_step_cost_limit(3.0, 0.99, 1000) == pytest.approx(
        3.0 * (1 - 0.99**1000) / (0.01 * 1000)
    )
    assert per_step_cost_limit(3.0, 0.5, 1) == pytest.approx(
        3.0
    )  # one-step episodes: the limit is d
    assert per_step_cost_limit(3.0, 1.0, 10) == 3.0


@given(d=st.floats(0.0, 100.0), gamma=st.floats(0.5, 0.999), T=st.integers(1, 2000))
def test_per_step_limit_is_discounted_share_of_d(d: float, gamma: float, T: int) -> None:
    limit = per_step_cost_limit(d, gamma, T)
    assert limit == pytest.approx(sum(gamma**t * d / T for t in range(T)), rel=1e-6, abs=1e-9)
    assert limit <= d + 1e-9


def test_bad_limits_raise() -> None:
    with pytest.raises(ValueError, match="cost_limit"):
        per_step_cost_limit(-1.0, 0.99, 10)
    with pytest.raises(ValueError, match="horizon"):
        per_step_cost_limit(1.0, 0.99, 0)
    with pytest.raises(ValueError, match="lambda_init"):
        Lagrange(0.0, 1e-3, 1.0)
    with pytest.raises(ValueError, match="lambda_lr"):
        Lagrange(0.5, 0.0, 1.0)


@given(init=st.floats(0.01, 10.0))
def test_initial_value(init: float) -> None:
    assert float(Lagrange(init, 1e-3, 1.0).value) == pytest.approx(init, rel=1e-5)


@given(measured=st.floats(-10, 10), limit=st.floats(-10, 10))
def test_lambda_moves_towards_the_constraint(measured: float, limit: float) -> None:
    lag = Lagrange(0.5, 1e-2, limit)
    before = float(lag.value)
    after = lag.update(measured)
    if measured > limit + 1e-6:
        assert after > before
    elif measured < limit - 1e-6:
        assert after < before


def test_lambda_max_clamps() -> None:
    lag = Lagrange(0.5, 1.0, 0.0, max_value=0.6)
    for _ in range(50):
        lag.update(10.0)
    assert float(lag.value) <= 0.6 + 1e-6


def test_state_round_trip() -> None:
    lag = Lagrange(0.5, 1e-2, 1.0)
    for c in (2.0, 3.0, 0.0):
        lag.update(c)
    tensors, meta = lag.state()
    other = Lagrange(0.5, 1e-2, 1.0)
    other.load_state(tensors, meta)
    assert float(other.value) == float(lag.value)
    assert lag.update(5.0) == other.update(5.0)


def _learner(**kw: object) -> SACLag:
    cfg = SACLagConfig(hidden_sizes=(8,), batch_size=8, **kw)  # type: ignore[arg-type]
    return SACLag(EnvDims(3, 3, 2), cfg, seed=0)


def test_per_step_rule_steps_every_k_env_steps() -> None:
    learner = _learner(lambda_interval_steps=10)
    batch = random_batch(8, 3, 3, 2)
    learner.on_env_steps(5)
    learner.update(batch)
    assert learner.constraint.updates == 0
    for total in (9, 10, 11):
        learner.on_env_steps(total)
        learner.update(batch)
    assert learner.constraint.updates == 1
    learner.on_env_steps(35)  # two blocks crossed in one call still give one step
    learner.update(batch)
    learner.update(batch)
    assert learner.constraint.updates == 2
    learner.on_epoch_end(100.0)  # the epoch hook does nothing under the per-step rule
    assert learner.constraint.updates == 2


def test_per_epoch_rule_uses_episode_cost_against_d() -> None:
    learner = _learner(lambda_rule="per_epoch", cost_limit=3.0, lambda_lr=0.1)
    assert learner.constraint.limit == 3.0
    lam0 = float(learner.constraint.value)
    learner.on_env_steps(10_000)
    learner.update(random_batch(8, 3, 3, 2))
    assert learner.constraint.updates == 0
    metrics = learner.on_epoch_end(10.0)
    assert metrics["train/lambda"] > lam0
    for _ in range(5):  # Adam has momentum: a few epochs under the limit turn λ around
        low = learner.on_epoch_end(0.0)["train/lambda"]
    assert low < metrics["train/lambda"]
    before = learner.constraint.updates
    learner.on_epoch_end(None)
    assert learner.constraint.updates == before


def test_default_config_follows_the_paper() -> None:
    cfg = SACLagConfig()
    assert (cfg.cost_limit, cfg.lambda_init, cfg.lambda_lr, cfg.lambda_interval_steps) == (
        3.0,
        0.5,
        5e-4,
        1000,
    )
    assert cfg.alpha == 0.2 and not cfg.learn_alpha and cfg.cost_aggregation == "min"
    assert cfg.lambda_limit == pytest.approx(3.0 * (1 - 0.99**1000) / (0.01 * 1000))
    assert math.isclose(float(_learner().constraint.value), 0.5, rel_tol=1e-6)


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="lambda_rule"):
        SACLagConfig(lambda_rule="sometimes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="cost_aggregation"):
        SACLagConfig(cost_aggregation="median")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gamma"):
        SACLagConfig(gamma=1.5)


def test_update_metrics_are_namespaced_floats() -> None:
    m = _learner().update(random_batch(8, 3, 3, 2))
    assert {
        "train/critic_loss",
        "train/cost_critic_loss",
        "train/actor_loss",
        "train/lambda",
        "train/q_cost",
    } <= set(m)
    assert all(isinstance(v, float) and k.startswith("train/") for k, v in m.items())
    _ = torch  # keep import for type checkers


def test_constraint_from_config_carries_the_rule_and_limit() -> None:
    cfg = SACLagConfig(lambda_rule="per_epoch", cost_limit=2.0, lambda_max=4.0)
    constraint = LagrangeConstraint.from_config(cfg)
    assert (constraint.rule, constraint.limit, constraint.multiplier.max_value) == (
        "per_epoch",
        2.0,
        4.0,
    )
    per_step = LagrangeConstraint.from_config(SACLagConfig(lambda_interval_steps=7))
    assert per_step.interval_steps == 7 and per_step.limit == SACLagConfig().lambda_limit
    with pytest.raises(ValueError, match="lambda_rule"):
        LagrangeConstraint(init=0.5, lr=1e-3, limit=1.0, rule="sometimes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="lambda_interval_steps"):
        LagrangeConstraint(init=0.5, lr=1e-3, limit=1.0, interval_steps=0)


def test_constraint_per_step_schedule_waits_for_an_update_and_a_measurement() -> None:
    constraint = LagrangeConstraint(init=0.5, lr=0.1, limit=1.0, interval_steps=10)
    constraint.on_env_steps(10, learner_updates=0)  # no update yet: nothing is due
    assert not constraint.step_due
    constraint.on_env_steps(25, learner_updates=3)
    assert constraint.step_due
    constraint.on_update(None)  # an update without Q_c keeps the step due
    assert constraint.step_due and constraint.updates == 0
    before = float(constraint.value)
    constraint.on_update(torch.tensor(5.0))  # Q_c above the limit: λ grows
    assert not constraint.step_due and constraint.updates == 1
    assert float(constraint.value) > before
    assert constraint.on_epoch_end(100.0) == {"train/lambda": float(constraint.value)}
    assert constraint.updates == 1  # the epoch rule is off under 'per_step'


def test_constraint_state_round_trip_and_missing_state() -> None:
    constraint = LagrangeConstraint(init=0.5, lr=0.1, limit=1.0, interval_steps=10)
    constraint.on_env_steps(30, learner_updates=1)
    constraint.on_update(torch.tensor(3.0))
    constraint.on_env_steps(40, learner_updates=2)
    tensors, meta = constraint.state_dict()
    assert "lagrange.raw" in tensors and all(name.startswith("lagrange.") for name in tensors)
    assert set(meta) == {"lagrange", "lambda_schedule"}
    other = LagrangeConstraint(init=0.5, lr=0.1, limit=1.0, interval_steps=10)
    other.load_state_dict(tensors, meta)
    assert (other.blocks, other.step_due, other.updates) == (4, True, 1)
    assert torch.equal(other.value, constraint.value)
    constraint.on_update(torch.tensor(0.0))
    other.on_update(torch.tensor(0.0))
    assert torch.equal(other.value, constraint.value)  # Adam's moments came along
    with pytest.raises(ValueError, match="no Lagrange multiplier state"):
        other.load_state_dict(tensors, {"lagrange": meta["lagrange"]})


def test_checkpoint_names_stay_those_of_older_checkpoints() -> None:
    """Old checkpoints load and the behaviour fingerprints hash tensor names: the layout of a
    SAC-Lag checkpoint is fixed."""
    learner = _learner()
    learner.on_env_steps(1)
    learner.update(random_batch(8, 3, 3, 2))
    tensors, meta = learner.state_dict()
    prefixes = {name.split(".")[0] for name in tensors}
    assert prefixes == {"actor", "critic", "target_critic", "log_alpha", "rng", "optim", "lagrange"}
    optims = {name.split(".")[1] for name in tensors if name.startswith("optim.")}
    assert optims == {"actor", "critic"}  # α is fixed: its optimizer has no state
    assert set(meta["param_groups"]) == {"actor", "critic", "alpha"}
    assert {"lagrange.raw", "rng.policy", "log_alpha"} <= set(tensors)
    assert set(meta) == {
        "algo",
        "config",
        "dims",
        "seed",
        "updates",
        "param_groups",
        "lagrange",
        "lambda_schedule",
    }


def _first_adam_step(init: float, lr: float, measured: float, limit: float) -> float:
    """λ after one Adam step on J = softplus(λ_raw)(d − C), by hand: the first Adam step moves
    λ_raw by lr · g / (|g| + ε) against g = σ(λ_raw)(d − C)."""
    raw = init + math.log(-math.expm1(-init))
    g = (1.0 / (1.0 + math.exp(-raw))) * (limit - measured)
    raw -= lr * g / (abs(g) + 1e-8)
    return math.log1p(math.exp(raw))


@given(
    init=st.floats(0.05, 5.0),
    lr=st.floats(1e-4, 0.1),
    measured=st.floats(-10, 10),
    limit=st.floats(0.0, 10),
)
def test_one_lambda_step_moves_it_by_the_expected_amount(
    init: float, lr: float, measured: float, limit: float
) -> None:
    expected = _first_adam_step(init, lr, measured, limit)
    assert Lagrange(init, lr, limit).update(measured) == pytest.approx(expected, rel=1e-5)


def test_each_rule_steps_lambda_by_the_expected_amount() -> None:
    """per_step: one step on the batch's Q_c against the per-step limit; per_epoch: one step on
    the epoch's mean episode cost against d. Over the limit λ rises by the hand-computed Adam
    step, under it λ falls."""
    for measured in (10.0, 0.01):
        epoch = _learner(lambda_rule="per_epoch", cost_limit=3.0, lambda_lr=0.1)
        lam = epoch.on_epoch_end(measured)["train/lambda"]
        assert lam == pytest.approx(_first_adam_step(0.5, 0.1, measured, 3.0), rel=1e-5)
        assert (lam > 0.5) == (measured > 3.0)
        step = LagrangeConstraint(init=0.5, lr=0.02, limit=0.2, rule="per_step", interval_steps=1)
        step.on_env_steps(1, learner_updates=1)
        step.on_update(torch.tensor(measured))
        assert float(step.value) == pytest.approx(
            _first_adam_step(0.5, 0.02, measured, 0.2), rel=1e-5
        )


@given(
    costs=st.lists(st.floats(0.0, 50.0), min_size=1, max_size=20),
    gains=st.tuples(st.floats(0.0, 2.0), st.floats(0.0, 2.0), st.floats(0.0, 2.0)),
    init=st.floats(0.0, 3.0),
)
def test_pid_lambda_follows_the_controller_by_hand(
    costs: list[float], gains: tuple[float, float, float], init: float
) -> None:
    """λ = max(0, K_p e + I + K_d max(0, C − C_prev)), I = max(0, I + K_i e), e = C − d."""
    limit, (kp, ki, kd) = 3.0, gains
    pid = PIDLagrange(init, gains, limit)
    integral, previous = init, None
    for c in costs:
        integral = max(0.0, integral + ki * (c - limit))
        rise = 0.0 if previous is None else max(0.0, c - previous)
        previous = c
        expected = max(0.0, kp * (c - limit) + integral + kd * rise)
        assert pid.update(c) == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert float(pid.value) == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_pid_lambda_rises_over_the_limit_falls_under_it_and_is_bounded() -> None:
    pid = PIDLagrange(0.5, (0.1, 0.05, 0.0), 3.0, max_value=2.0)
    rising = [pid.update(10.0) for _ in range(5)]
    assert rising == sorted(rising) and rising[0] > 0.5
    assert max(pid.update(1000.0) for _ in range(100)) == 2.0  # λ_max caps it
    falling = [pid.update(0.0) for _ in range(300)]
    assert falling[-1] == 0.0 and pid.integral == 0.0  # the integral does not go negative
    with pytest.raises(ValueError, match="lambda_pid gains"):
        PIDLagrange(0.5, (0.1, -1.0, 0.0), 3.0)
    with pytest.raises(ValueError, match="lambda_pid must be 3 finite gains"):
        SACLagConfig(lambda_pid=(0.1, math.nan, 0.0))


def test_the_pid_rule_steps_once_per_epoch_and_survives_a_checkpoint(tmp_path: Path) -> None:
    learner = _learner(lambda_rule="pid", cost_limit=3.0, lambda_pid=(0.1, 0.02, 0.5))
    assert learner.constraint.limit == 3.0
    learner.on_env_steps(10_000)
    learner.update(random_batch(8, 3, 3, 2))
    assert learner.constraint.updates == 0  # no per-step λ step under the pid rule
    lam = learner.on_epoch_end(13.0)["train/lambda"]
    assert lam == pytest.approx(0.1 * 10 + (0.5 + 0.02 * 10))
    learner.on_epoch_end(15.0)
    learner.save(tmp_path / "pid")
    restored = SACLag.load(tmp_path / "pid")
    assert restored.constraint.multiplier.previous == 15.0
    assert restored.on_epoch_end(2.0) == learner.on_epoch_end(2.0)
