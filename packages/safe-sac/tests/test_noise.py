"""Colored exploration noise: one (1/f)^β sequence per env and episode, fed to the actor."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import seeds

from safe_sac import SquashedGaussianActor
from safe_sac.noise import EpisodeNoise, powerlaw_noise

betas = st.sampled_from([0.0, 0.5, 1.0, 2.0])


def lag1_correlation(seq: np.ndarray) -> float:
    """Pooled correlation of ε_t and ε_{t+1} over sequences (k, horizon)."""
    return float(np.corrcoef(seq[:, :-1].ravel(), seq[:, 1:].ravel())[0, 1])


@given(
    beta=betas, n=st.integers(1, 5), dim=st.integers(1, 3), horizon=st.integers(2, 40), seed=seeds
)
def test_a_sequence_is_fixed_within_an_episode_and_replaced_on_restart(
    beta: float, n: int, dim: int, horizon: int, seed: int
) -> None:
    noise = EpisodeNoise(beta, n, dim, horizon)
    rng = np.random.default_rng(seed)
    steps = rng.integers(0, horizon, n)
    first = noise.sample(steps, rng)
    assert first.shape == (n, dim) and first.dtype == np.float32 and np.isfinite(first).all()
    np.testing.assert_array_equal(noise.sample(steps, rng), first)  # no restart: same sequence
    which = rng.random(n) < 0.5
    noise.restart(which)
    again = noise.sample(steps, rng)
    np.testing.assert_array_equal(again[~which], first[~which])  # untouched envs keep theirs
    assert not np.any(np.all(again[which] == first[which], axis=1))  # restarted envs redraw


@given(beta=betas, seed=seeds)
def test_the_same_rng_state_draws_the_same_sequences(beta: float, seed: int) -> None:
    a, b = EpisodeNoise(beta, 3, 2, 16), EpisodeNoise(beta, 3, 2, 16)
    ra, rb = np.random.default_rng(seed), np.random.default_rng(seed)
    for t in range(16):
        np.testing.assert_array_equal(a.sample(np.full(3, t), ra), b.sample(np.full(3, t), rb))


def test_each_sample_is_standard_normal_and_beta_sets_the_correlation() -> None:
    horizon, k = 200, 400
    lag1 = {}
    for beta in (0.0, 1.0, 2.0):
        noise = EpisodeNoise(beta, k, 1, horizon)
        rng = np.random.default_rng(7)
        seq = np.stack([noise.sample(np.full(k, t), rng)[:, 0] for t in range(horizon)], axis=1)
        # each step's marginal over episodes is N(0, 1) whatever the colour
        assert abs(seq[:, 50].mean()) < 0.15 and abs(seq[:, 50].std() - 1.0) < 0.1
        assert abs(seq.std() - 1.0) < 0.1
        lag1[beta] = lag1_correlation(seq)
    assert abs(lag1[0.0]) < 0.03  # white: independent steps
    assert 0.3 < lag1[1.0] < 0.9  # pink
    assert lag1[2.0] > 0.95  # red: a random walk


def test_bad_arguments_name_the_field_and_value() -> None:
    with pytest.raises(ValueError, match="beta must be finite and >= 0, got -1.0"):
        EpisodeNoise(-1.0, 1, 1, 10)
    with pytest.raises(ValueError, match="beta must be finite and >= 0, got nan"):
        EpisodeNoise(float("nan"), 1, 1, 10)
    with pytest.raises(ValueError, match="beta must be finite and >= 0, got True"):
        EpisodeNoise(True, 1, 1, 10)
    with pytest.raises(ValueError, match="n_envs must be >= 1, got 0"):
        EpisodeNoise(1.0, 0, 1, 10)
    with pytest.raises(ValueError, match="horizon must be >= 2, got 1"):
        EpisodeNoise(1.0, 1, 1, 1)
    noise = EpisodeNoise(1.0, 2, 1, 10)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="episode step 10 is outside the noise horizon"):
        noise.sample(np.array([0, 10]), rng)
    with pytest.raises(ValueError, match=r"steps must have shape \(2,\), got \(3,\)"):
        noise.sample(np.zeros(3, int), rng)


@given(seed=seeds, act=st.integers(1, 3))
def test_the_actor_uses_given_noise_as_its_epsilon_and_leaves_its_generator(
    seed: int, act: int
) -> None:
    actor = SquashedGaussianActor(4, act, (8,), generator=torch.Generator().manual_seed(seed))
    x = torch.randn(5, 4, generator=torch.Generator().manual_seed(seed + 1))
    eps = torch.randn(5, act, generator=torch.Generator().manual_seed(seed + 2))
    gen = torch.Generator().manual_seed(seed + 3)
    state = gen.get_state()
    a = actor.sample(x, generator=gen, noise=eps)
    assert torch.equal(gen.get_state(), state)
    mean, log_std = actor.distribution_params(x)
    torch.testing.assert_close(a, torch.tanh(mean + log_std.exp() * eps))
    # the same ε drawn by the generator gives the same action as passing it
    torch.testing.assert_close(
        actor.sample(x, generator=torch.Generator().manual_seed(seed + 2)), a
    )
    with pytest.raises(ValueError, match=rf"noise must have shape \(5, {act}\)"):
        actor.sample(x, noise=torch.zeros(5, act + 1))


@pytest.mark.parametrize("beta", [0.0, 1.0, 2.0])
def test_the_power_spectrum_falls_like_f_to_the_minus_beta(beta: float) -> None:
    n = 256
    y = powerlaw_noise(beta, (2000, n), np.random.default_rng(3))
    power = (np.abs(np.fft.rfft(y, axis=-1)) ** 2).mean(axis=0)
    freqs = np.fft.rfftfreq(n)
    k = slice(1, n // 2)  # the complex coefficients
    slope = np.polyfit(np.log(freqs[k]), np.log(power[k]), 1)[0]
    assert abs(slope + beta) < 0.05
    assert abs(y.var() - 1.0) < 0.02
