"""Temporally correlated ("colored") exploration noise for SAC's action samples.

SAC acts with a = tanh(μ + σ ε) and a fresh standard normal ε at every step. On systems that
integrate their inputs, such as a car steered by its steering *rate*, independent draws average
out and the agent hardly leaves the neighbourhood of its mean behaviour. Colored-noise SAC
(Eberhard et al., "Pink Noise Is All You Need", ICLR 2023) replaces the per-step ε with one
Gaussian sequence per episode whose power spectrum falls like (1/f)^β: β = 0 is white noise
(standard SAC), β = 1 is pink noise, and β = 2 is red (Brownian) noise. Every sample of the
sequence is still standard normal, so the policy's distribution at each step is unchanged; only
consecutive samples are correlated.

:class:`EpisodeNoise` keeps one sequence per env and draws a new one, lazily, the first time an
env acts in a new episode. The sequences come from :func:`powerlaw_noise`, Timmer & König's
method (Gaussian Fourier coefficients scaled by f^(-β/2)), normalised so that every sample has
exactly unit variance. The ``colorednoise`` package implements the same method, but its
normalisation leaves out the constant (f = 0) term, so its samples have a variance above 1,
the more so the redder the noise, and the policy's σ would be off by that factor.
"""

from __future__ import annotations

import math

import numpy as np


def powerlaw_noise(beta: float, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise with power spectrum ∝ (1/f)^β along the last axis of ``shape``, every sample
    N(0, 1) (independent along the other axes).

    Below the lowest frequency 1/n of an n-step sequence the spectrum is flat: the constant term
    gets that frequency's scale, so a sequence also has a random offset (for red noise, a drift
    that lasts the whole episode).
    """
    n = int(shape[-1])
    if n < 2:
        raise ValueError(f"a noise sequence needs at least 2 steps, got {n}")
    freqs = np.fft.rfftfreq(n)
    freqs[0] = freqs[1]
    scale = freqs ** (-float(beta) / 2.0)
    coeff_shape = (*shape[:-1], freqs.size)
    real = rng.standard_normal(coeff_shape) * scale
    imag = rng.standard_normal(coeff_shape) * scale
    # the constant term (and, for even n, the Nyquist term) is real: give it the same power
    real[..., 0] *= math.sqrt(2.0)
    imag[..., 0] = 0.0
    last_complex = (n - 1) // 2
    power = scale**2
    variance = power[0] + 2.0 * power[1 : last_complex + 1].sum()
    if n % 2 == 0:
        real[..., -1] *= math.sqrt(2.0)
        imag[..., -1] = 0.0
        variance += power[-1]
    variance *= 2.0 / n**2  # Var(y_t) of irfft, the same at every t
    out: np.ndarray = np.fft.irfft(real + 1j * imag, n=n, axis=-1) / math.sqrt(variance)
    return out


class EpisodeNoise:
    """One (1/f)^β Gaussian noise sequence per env and episode.

    Args:
        beta: spectral exponent β ≥ 0 (0 white, 1 pink, 2 red).
        n_envs: number of envs.
        action_dim: action entries per step (independent sequences).
        horizon: the longest episode, in steps (the length of each sequence, at least 2).
    """

    def __init__(self, beta: float, n_envs: int, action_dim: int, horizon: int) -> None:
        if isinstance(beta, bool) or not (math.isfinite(beta) and beta >= 0.0):
            raise ValueError(f"beta must be finite and >= 0, got {beta!r}")
        for name, value in (("n_envs", n_envs), ("action_dim", action_dim)):
            if int(value) < 1:
                raise ValueError(f"{name} must be >= 1, got {value!r}")
        if int(horizon) < 2:  # a one-sample sequence has no spectrum to shape
            raise ValueError(f"horizon must be >= 2, got {horizon!r}")
        self.beta = float(beta)
        self.horizon = int(horizon)
        self._seq = np.zeros((int(n_envs), self.horizon, int(action_dim)), np.float32)
        self._stale = np.ones(int(n_envs), bool)

    def restart(self, which: np.ndarray) -> None:
        """Envs ``which`` (bool mask) begin new episodes: they get new sequences at their next
        :meth:`sample` (drawn then, so the draw does not depend on when episodes were reset)."""
        self._stale |= np.asarray(which, bool)

    def sample(self, steps: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """ε (n_envs, action_dim) for each env at its step ``steps[i]`` of the episode.

        Envs marked by :meth:`restart` first draw new sequences from ``rng``, in env order."""
        steps = np.asarray(steps, np.int64)
        n = self._seq.shape[0]
        if steps.shape != (n,):
            raise ValueError(f"steps must have shape ({n},), got {steps.shape}")
        if np.any((steps < 0) | (steps >= self.horizon)):
            bad = int(steps[(steps < 0) | (steps >= self.horizon)][0])
            raise ValueError(f"episode step {bad} is outside the noise horizon [0, {self.horizon})")
        stale = np.flatnonzero(self._stale)
        if stale.size:
            k, dim = stale.size, self._seq.shape[2]
            # powerlaw_noise puts time on the last axis; we store (env, time, action entry)
            fresh = powerlaw_noise(self.beta, (k, dim, self.horizon), rng)
            self._seq[stale] = np.swapaxes(fresh, 1, 2)
            self._stale[:] = False
        out: np.ndarray = self._seq[np.arange(n), steps]
        return out
