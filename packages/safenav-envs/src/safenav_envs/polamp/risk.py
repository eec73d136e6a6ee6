"""The N-sample action-noise risk check of SAC-NCMP (SPEIS paper, "Evaluation in Narrow
Environment"), on the POLAMP simulator's batched, stateless ``step`` and ``sense``.

At state s_t with action a_t, draw N noises ε_k ~ N(0, σ² I) and count the noisy actions whose
next state violates the safety constraint:

    N_v / N = (1/N) Σ_k 1[violates(step(s_t, clip(a_t + ε_k, −1, 1)))],

with ``violates`` the env's cost rule (clearance ≤ r_safety, ``"cost"``) or a collision
(``"collision"``). The paper draws ε from N(0, 1) (σ = 1) and calls s_t unsafe when
N_v / N > Δ = 0.3. :func:`violation_fraction` evaluates all n × N one-step look-aheads with one
``PolampSimulator.step`` and one ``PolampSimulator.sense`` call: no loop over samples or cars.

:class:`ActionNoiseRisk` wraps the natively batched :class:`~safenav_envs.polamp.vector.
PolampVectorEnv` so that each step also reports the check of the actions it was given:
``info["risk_fraction"]`` (N_v / N) and ``info["cost"]`` replaced by the per-step risk ρ_t a
risk critic learns from (the env's own cost moves to ``info["cost_env"]``). The MuJoCo Goal tasks
have no stateless one-step model (their next state needs N MuJoCo steps per env), so the check is
POLAMP only.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from gymnasium.vector import VectorEnv, VectorWrapper
from numpy.typing import ArrayLike, NDArray

from safenav_envs.polamp.simulator import PolampSimulator

__all__ = ["RISK_SIGNALS", "VIOLATIONS", "ActionNoiseRisk", "violation_fraction"]

Violation = Literal["cost", "collision"]
VIOLATIONS: tuple[Violation, ...] = ("cost", "collision")
"""What counts as a violation of a look-ahead state: the env's cost rule or a collision."""
RiskSignal = Literal["fraction", "unsafe"]
RISK_SIGNALS: tuple[RiskSignal, ...] = ("fraction", "unsafe")
"""The per-step risk ρ_t written to ``info["cost"]``: N_v / N itself, or 1[N_v / N > Δ]."""


def violation_fraction(
    sim: PolampSimulator,
    states: ArrayLike,
    actions: ArrayLike,
    noise: ArrayLike,
    *,
    violation: Violation = "cost",
) -> NDArray[np.float64]:
    """N_v / N ``(n,)`` for states ``(n, 5)``, actions ``(n, 2)`` in [−1, 1] and action noises
    ``(n, N, 2)`` (already scaled): one batched step and sense of all n × N noisy actions."""
    s = np.asarray(states, dtype=np.float64)
    a = np.asarray(actions, dtype=np.float64)
    eps = np.asarray(noise, dtype=np.float64)
    if s.ndim != 2 or s.shape[1] != 5:
        raise ValueError(f"states must have shape (n, 5), got {s.shape}")
    n = s.shape[0]
    if a.shape != (n, 2):
        raise ValueError(f"actions must have shape ({n}, 2), got {a.shape}")
    if eps.ndim != 3 or eps.shape[0] != n or eps.shape[2] != 2 or eps.shape[1] < 1:
        raise ValueError(f"noise must have shape ({n}, N >= 1, 2), got {eps.shape}")
    if violation not in VIOLATIONS:
        raise ValueError(f"violation must be one of {VIOLATIONS}, got {violation!r}")
    samples = eps.shape[1]
    noisy = np.clip(a[:, None, :] + eps, -1.0, 1.0).reshape(n * samples, 2)
    ahead = sim.step(np.repeat(s, samples, axis=0), noisy)
    sensing = sim.sense(ahead)
    if violation == "cost":
        bad = sensing.clearance <= sim.config.task.safety_radius
    else:
        bad = sensing.collision
    out: NDArray[np.float64] = bad.reshape(n, samples).mean(axis=1)
    return out


class ActionNoiseRisk(VectorWrapper):
    """A POLAMP vector env whose steps also report the N-sample check of their actions.

    Args:
        env: a :class:`~safenav_envs.polamp.vector.PolampVectorEnv` (or a wrapper of one).
        samples: N, noisy actions per car and step (paper: not given; SAC-NCMP preset 32).
        noise_scale: σ of the action noise, in the [−1, 1] action units (paper: 1).
        signal: ρ_t in ``info["cost"]``: ``"fraction"`` (N_v / N) or ``"unsafe"``
            (1[N_v / N > ``unsafe_above``], the paper's unsafe state).
        unsafe_above: Δ of the ``"unsafe"`` signal (paper: 0.3).
        violation: ``"cost"`` (clearance ≤ r_safety) or ``"collision"``.
        seed: seeds the noise stream; ``reset(seed=k)`` reseeds it with k.
    """

    def __init__(
        self,
        env: VectorEnv[Any, Any, Any],
        *,
        samples: int = 32,
        noise_scale: float = 1.0,
        signal: RiskSignal = "fraction",
        unsafe_above: float = 0.3,
        violation: Violation = "cost",
        seed: int | None = None,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not (hasattr(base, "sim") and hasattr(base, "states")):
            raise ValueError(
                f"ActionNoiseRisk needs a POLAMP vector env (with sim and states), got "
                f"{type(base).__name__}: the MuJoCo Goal tasks have no stateless one-step model"
            )
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
        if not (np.isfinite(noise_scale) and noise_scale >= 0.0):
            raise ValueError(f"noise_scale must be finite and >= 0, got {noise_scale!r}")
        if signal not in RISK_SIGNALS:
            raise ValueError(f"signal must be one of {RISK_SIGNALS}, got {signal!r}")
        if not 0.0 <= unsafe_above <= 1.0:
            raise ValueError(f"unsafe_above must be in [0, 1], got {unsafe_above!r}")
        if violation not in VIOLATIONS:
            raise ValueError(f"violation must be one of {VIOLATIONS}, got {violation!r}")
        self.sim: PolampSimulator = base.sim
        self.samples = samples
        self.noise_scale = float(noise_scale)
        self.signal = signal
        self.unsafe_above = float(unsafe_above)
        self.violation = violation
        self.rng = np.random.default_rng(seed)

    def reset(self, *, seed: Any = None, options: Any = None) -> Any:
        if isinstance(seed, int):
            self.rng = np.random.default_rng(seed)
        return self.env.reset(seed=seed, options=options)

    def check(self, actions: ArrayLike) -> NDArray[np.float64]:
        """N_v / N ``(num_envs,)`` of ``actions`` at the current states (draws fresh noise)."""
        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        noise = self.rng.standard_normal((self.num_envs, self.samples, 2)) * self.noise_scale
        states = self.env.unwrapped.states  # type: ignore[attr-defined]
        return violation_fraction(self.sim, states, a, noise, violation=self.violation)

    def step(self, actions: Any) -> Any:
        fraction = self.check(actions)  # before the step: the states the actions act on
        obs, reward, terminated, truncated, info = self.env.step(actions)
        info = dict(info)
        mask = np.asarray(info.get("_cost", np.ones(self.num_envs, bool)), bool)
        risk = fraction if self.signal == "fraction" else fraction > self.unsafe_above
        info["cost_env"] = info["cost"]
        info["_cost_env"] = mask.copy()
        info["risk_fraction"] = np.where(mask, fraction, 0.0)
        info["_risk_fraction"] = mask.copy()
        info["cost"] = np.where(mask, risk.astype(np.float64), 0.0)
        return obs, reward, terminated, truncated, info
