"""The pure SPEIS losses on hand-made batches.

Every sign of the actor loss is guarded: ``benchmarks/mutation_check.py`` flips each of these,
one at a time, and checks that a test here fails: +α KL, −min Q_r, +λ Q_c, the entropy floor's
+β log π, and the KL estimate log π − log π_prior.
"""

from __future__ import annotations

import copy
import math

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from speis_strategies import hand_batch, make_learner, problem_sizes

from safe_sac.nets import squashed_log_prob
from speis import compute_actor_loss, compute_losses, subgoal_prior_log_prob


def _losses(learner, batch, **kw):  # type: ignore[no-untyped-def]
    cfg = learner.config
    return compute_losses(
        learner.nets,
        learner.target_actor,
        learner.subgoal_trainer.policy,
        batch,
        gamma=cfg.gamma,
        alpha=kw.pop("alpha", cfg.alpha),
        prior_samples=cfg.prior_samples,
        subgoal_config=cfg.subgoal,
        lagrange_lambda=learner.lagrange_lambda(),
        cost_aggregation=cfg.cost_aggregation,
        generator=torch.Generator().manual_seed(kw.pop("seed", 0)),
    )


@given(problem_sizes(), st.booleans())
def test_losses_are_finite_scalars_of_the_right_shape(sizes, safety) -> None:  # type: ignore[no-untyped-def]
    n, d, a, k = sizes
    learner = make_learner(d, a, prior_samples=k, safety=safety)
    losses = _losses(learner, hand_batch(n, d, a))
    scalars = [losses.critic.critic, losses.actor.actor, losses.subgoal.loss, losses.actor.kl]
    if safety:
        assert losses.critic.cost_critic is not None and losses.actor.q_cost is not None
        scalars += [losses.critic.cost_critic, losses.actor.q_cost]
    else:
        assert losses.critic.cost_critic is None and losses.actor.q_cost is None
    for value in scalars:
        assert value.shape == () and math.isfinite(float(value.detach()))
    assert losses.subgoal.weights.shape == (n,)


@given(problem_sizes(), st.integers(0, 2**31 - 1))
def test_kl_is_zero_when_the_prior_is_the_policy(sizes, seed) -> None:  # type: ignore[no-untyped-def]
    """Target actor == actor and every subgoal == the goal ⇒ π_prior = π ⇒ KL estimate 0."""
    n, d, a, k = sizes
    learner = make_learner(d, a, seed=seed % 1000)
    batch = hand_batch(n, d, a, seed=seed)
    target = copy.deepcopy(learner.nets.actor)
    subgoals = batch.goal.unsqueeze(0).expand(k, n, d)
    out = compute_actor_loss(
        learner.nets,
        target,
        batch.obs,
        batch.goal,
        subgoals,
        alpha=1.0,
        generator=torch.Generator().manual_seed(seed),
    )
    assert abs(float(out.kl)) < 1e-4


def test_kl_is_positive_in_expectation_for_a_different_prior() -> None:
    learner = make_learner(4, 2)
    batch = hand_batch(256, 4, 2)
    subgoals = torch.randn(3, 256, 4, generator=torch.Generator().manual_seed(1)) * 3
    out = compute_actor_loss(
        learner.nets,
        learner.target_actor,
        batch.obs,
        batch.goal,
        subgoals,
        alpha=1.0,
        generator=torch.Generator().manual_seed(0),
    )
    assert float(out.kl) > 0.0


@given(problem_sizes(), st.integers(0, 1000))
def test_prior_is_the_log_of_the_mean_density(sizes, seed) -> None:  # type: ignore[no-untyped-def]
    """subgoal_prior_log_prob == log((1/K) Σ_k π_target(a | s, s_g^k)), computed row by row."""
    n, d, a, k = sizes
    learner = make_learner(d, a, seed=seed)
    g = torch.Generator().manual_seed(seed)
    obs, subgoals = torch.randn(n, d, generator=g), torch.randn(k, n, d, generator=g)
    u = torch.randn(n, a, generator=g)
    got = subgoal_prior_log_prob(learner.target_actor, obs, u, subgoals)
    densities = []
    for j in range(k):
        mean, log_std = learner.target_actor.distribution_params(torch.cat((obs, subgoals[j]), -1))
        densities.append(squashed_log_prob(u, (u - mean) / log_std.exp(), log_std).double().exp())
    expected = torch.log(torch.stack(densities).mean(0))
    torch.testing.assert_close(got.double(), expected, rtol=1e-4, atol=1e-4)


def test_prior_rejects_misshaped_subgoals() -> None:
    learner = make_learner(4, 2)
    with pytest.raises(ValueError, match="subgoals must have shape"):
        subgoal_prior_log_prob(
            learner.target_actor, torch.zeros(3, 4), torch.zeros(3, 2), torch.zeros(3, 4)
        )


def test_actor_loss_is_alpha_kl_minus_q_plus_lambda_qc() -> None:
    """Same noise: loss(α, λ) − loss(0, 0) = α·KL + λ·Q_c (the terms of Eq. safe_policy_improvement),
    and the entropy floor adds β·E[log π]."""
    learner = make_learner(4, 2)
    batch = hand_batch(32, 4, 2)
    subgoals = torch.randn(3, 32, 4, generator=torch.Generator().manual_seed(2))

    def run(alpha: float, lam: float | None, beta: float | None = None):  # type: ignore[no-untyped-def]
        return compute_actor_loss(
            learner.nets,
            learner.target_actor,
            batch.obs,
            batch.goal,
            subgoals,
            alpha=alpha,
            lagrange_lambda=None if lam is None else torch.tensor(lam),
            generator=torch.Generator().manual_seed(7),
            entropy_coef=None if beta is None else torch.tensor(beta),
        )

    base, full = run(0.0, None), run(0.7, 2.0)
    floored = run(0.7, 2.0, 0.3)
    assert float(floored.log_prob) == float(full.log_prob)  # same noise, same actions
    assert float(floored.actor.detach()) == pytest.approx(
        float(full.actor.detach()) + 0.3 * float(full.log_prob), rel=1e-5, abs=1e-5
    )
    assert base.q_cost is not None
    expected = float(base.actor.detach()) + 0.7 * float(base.kl) + 2.0 * float(base.q_cost)
    assert float(full.actor.detach()) == pytest.approx(expected, rel=1e-5, abs=1e-5)
    assert float(base.actor.detach()) == pytest.approx(-float(base.q_reward), rel=1e-6, abs=1e-6)


def test_actor_loss_only_moves_the_actor() -> None:
    learner = make_learner(4, 2)
    batch = hand_batch(16, 4, 2)
    losses = _losses(learner, batch)
    losses.actor.actor.backward()
    assert all(p.grad is not None for p in learner.nets.actor.parameters())
    for module in (learner.nets.critic, learner.target_actor, learner.subgoal_trainer.policy):
        assert all(p.grad is None for p in module.parameters())


def test_lambda_without_cost_critics_is_rejected() -> None:
    learner = make_learner(4, 2, safety=False)
    batch = hand_batch(4, 4, 2)
    with pytest.raises(ValueError, match="cost critics"):
        compute_actor_loss(
            learner.nets,
            learner.target_actor,
            batch.obs,
            batch.goal,
            batch.goal.unsqueeze(0),
            alpha=1.0,
            lagrange_lambda=torch.tensor(1.0),
        )


def test_compute_losses_needs_subgoal_candidates() -> None:
    learner = make_learner(4, 2)
    batch = hand_batch(4, 4, 2)
    bad = type(batch)(**{**batch.__dict__, "state_samples": None})
    with pytest.raises(ValueError, match="state_samples"):
        _losses(learner, bad)
