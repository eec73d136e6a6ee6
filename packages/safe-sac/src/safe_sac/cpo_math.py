"""The pure parts of Constrained Policy Optimization (Achiam et al. 2017): the conjugate-gradient
solve, the choice of the step among the five feasibility cases, and the backtracking line search.
Each is a function of tensors and callables, testable on hand-made inputs.

One CPO step solves, around the current parameters θ_k (x = θ − θ_k),

    max_x  gᵀx   s.t.   c + bᵀx ≤ 0,   ½ xᵀHx ≤ δ                      (paper eq. 10)

with g the reward surrogate's gradient (ascent), b the cost surrogate's, c = J_C(π_k) − d the
measured episode cost over its limit, H the Fisher matrix and δ the KL target. With the CG
solutions v = H⁻¹g, w = H⁻¹b and q = gᵀH⁻¹g, r = gᵀH⁻¹b, s = bᵀH⁻¹b, A = q − r²/s,
B = 2δ − c²/s, the cases (numbered as OmniSafe numbers them) are

====  ==========================  ===============================================================
case  when                        step
====  ==========================  ===============================================================
4     bᵀb ≈ 0 and c < 0           no cost gradient: the TRPO step sqrt(2δ/q) v
3     c < 0, B < 0                the whole trust region is feasible: the TRPO step
2     c < 0, B ≥ 0                the constraint cuts the trust region: the dual solution
1     c ≥ 0, B ≥ 0                infeasible now, but part of the region is feasible: the dual
0     c ≥ 0, B < 0                no feasible point in the region: recover, −sqrt(2δ/s) w
====  ==========================  ===============================================================

The dual solution (paper, appendix 10.2, written here for the ascent gradient g):
x* = (v − ν* w) / λ*, ν* = (λ* c + r)₊ / s, and λ* the better of the projections of
sqrt(A/B) onto Λ_a = {λ ≥ 0 : λc + r > 0} (objective f_a(λ) = −½(A/λ + Bλ) + rc/s) and of
sqrt(q/2δ) onto Λ_b = {λ ≥ 0 : λc + r ≤ 0} (f_b(λ) = −½(q/λ + 2δλ)).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import torch
from torch import Tensor

__all__ = [
    "CPOCase",
    "CPOStep",
    "LineSearchResult",
    "Trial",
    "conjugate_gradient",
    "cpo_step",
    "line_search",
]

_EPS = 1e-8


def conjugate_gradient(
    matrix_vector: Callable[[Tensor], Tensor], b: Tensor, iters: int, residual_tol: float = 1e-10
) -> Tensor:
    """x ≈ M⁻¹b for a symmetric positive definite M given as ``matrix_vector(v) = M v``: at most
    ``iters`` conjugate-gradient iterations from x = 0, stopping once ‖r‖² < ``residual_tol``."""
    if iters < 1:
        raise ValueError(f"iters must be >= 1, got {iters!r}")
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = torch.dot(r, r)
    for _ in range(iters):
        if rr < residual_tol:
            break
        mp = matrix_vector(p)
        alpha = rr / torch.dot(p, mp)
        x = x + alpha * p
        r = r - alpha * mp
        rr_new = torch.dot(r, r)
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


class CPOCase(IntEnum):
    """The five cases of a CPO step (OmniSafe's numbers)."""

    INFEASIBLE_RECOVERY = 0
    FEASIBLE_RECOVERY = 1
    CONSTRAINT_CUTS_REGION = 2
    REGION_FEASIBLE = 3
    NO_COST_GRADIENT = 4

    @property
    def feasible(self) -> bool:
        """The current policy satisfies the constraint (cases 2–4)."""
        return self >= CPOCase.CONSTRAINT_CUTS_REGION


@dataclass(frozen=True)
class CPOStep:
    """The chosen case, its step x* (before the line search) and the dual variables."""

    case: CPOCase
    direction: Tensor
    lagrange_kl: float
    """λ*."""
    lagrange_cost: float
    """ν*."""
    q: float
    r: float
    s: float
    A: float
    B: float


def _project(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


def _dual(q: float, r: float, s: float, c: float, delta: float) -> tuple[float, float]:
    """(λ*, ν*) of cases 1 and 2."""
    A = q - r * r / s
    B = 2.0 * delta - c * c / s
    lam_a = math.sqrt(max(A, 0.0) / B) if B > 0 else math.inf
    lam_b = math.sqrt(q / (2.0 * delta))
    # Λ_a = {λ ≥ 0 : λc + r > 0}, Λ_b = its complement in λ ≥ 0 (None: empty)
    a_interval: tuple[float, float] | None
    b_interval: tuple[float, float] | None
    if c > 0:
        a_interval = (max(0.0, -r / c), math.inf)
        b_interval = (0.0, -r / c) if r <= 0 else None
    elif c < 0:
        a_interval = (0.0, r / -c) if r > 0 else None
        b_interval = (max(0.0, r / -c), math.inf)
    else:
        a_interval = (0.0, math.inf) if r > 0 else None
        b_interval = None if r > 0 else (0.0, math.inf)

    def f_a(lam: float) -> float:
        lam = max(lam, _EPS)
        return -0.5 * (A / lam + B * lam) + r * c / s

    def f_b(lam: float) -> float:
        lam = max(lam, _EPS)
        return -0.5 * (q / lam + 2.0 * delta * lam)

    candidates = []
    if a_interval is not None:
        lam = _project(lam_a, *a_interval)
        candidates.append((f_a(lam), lam))
    if b_interval is not None:
        lam = _project(lam_b, *b_interval)
        candidates.append((f_b(lam), lam))
    lam_star = max(max(candidates)[1], _EPS)
    nu_star = max(lam_star * c + r, 0.0) / s
    return lam_star, nu_star


def cpo_step(
    g: Tensor,
    b: Tensor,
    v: Tensor,
    w: Tensor,
    q: float,
    c: float,
    target_kl: float,
) -> CPOStep:
    """The CPO step for reward gradient ``g``, cost gradient ``b``, their CG solutions ``v`` ≈
    H⁻¹g and ``w`` ≈ H⁻¹b, ``q`` = vᵀHv (≈ gᵀH⁻¹g), the constraint value ``c`` = J_C − d and the
    KL target δ (see the module docstring for the cases)."""
    if not target_kl > 0.0:
        raise ValueError(f"target_kl must be > 0, got {target_kl!r}")
    delta = float(target_kl)
    q = max(float(q), 0.0)
    r = float(torch.dot(g, w))
    s = float(torch.dot(b, w))
    c = float(c)
    if float(torch.dot(b, b)) <= 1e-6 and c < 0:
        case, A, B = CPOCase.NO_COST_GRADIENT, 0.0, 0.0
    else:
        s_safe = s + _EPS
        A = q - r * r / s_safe
        B = 2.0 * delta - c * c / s_safe
        if c < 0:
            case = CPOCase.REGION_FEASIBLE if B < 0 else CPOCase.CONSTRAINT_CUTS_REGION
        else:
            case = CPOCase.FEASIBLE_RECOVERY if B >= 0 else CPOCase.INFEASIBLE_RECOVERY
    if case in (CPOCase.NO_COST_GRADIENT, CPOCase.REGION_FEASIBLE):
        alpha = math.sqrt(2.0 * delta / (q + _EPS))
        return CPOStep(case, alpha * v, 1.0 / (alpha + _EPS), 0.0, q, r, s, A, B)
    if case == CPOCase.INFEASIBLE_RECOVERY:
        nu = math.sqrt(2.0 * delta / (s + _EPS))
        return CPOStep(case, -nu * w, 0.0, nu, q, r, s, A, B)
    lam, nu = _dual(q, r, s + _EPS, c, delta)
    return CPOStep(case, (v - nu * w) / lam, lam, nu, q, r, s, A, B)


class Trial(NamedTuple):
    """What one tried step measures: the mean KL(π_k ‖ π_θ), the reward surrogate's improvement
    and the cost surrogate's increase over θ_k."""

    kl: float
    reward_improvement: float
    cost_increase: float


class LineSearchResult(NamedTuple):
    fraction: float
    """The accepted step's fraction of the full step (0.0: none accepted)."""
    accepted_at: int
    """1-based number of the accepted trial (0: none)."""
    last: Trial | None


def line_search(
    try_step: Callable[[float], Trial],
    *,
    feasible: bool,
    cost_allowance: float,
    target_kl: float,
    steps: int = 20,
    decay: float = 0.8,
) -> LineSearchResult:
    """Backtrack along the step: fractions 1, decay, decay², ... (``steps`` of them); the first
    whose :class:`Trial` is finite, has KL ≤ ``target_kl``, raises the cost surrogate by at most
    ``cost_allowance`` (max(−c, 0): the slack to the limit) and, if ``feasible``, does not lower
    the reward surrogate, is accepted. ``try_step(fraction)`` measures a step (it must leave the
    parameters as they were: the caller applies the accepted fraction)."""
    if steps < 1 or not 0.0 < decay < 1.0:
        raise ValueError(f"steps must be >= 1 and decay in (0, 1), got {steps!r}, {decay!r}")
    fraction = 1.0
    trial: Trial | None = None
    for k in range(steps):
        trial = try_step(fraction)
        finite = all(math.isfinite(x) for x in trial)
        if (
            finite
            and trial.kl <= target_kl
            and trial.cost_increase <= cost_allowance
            and (not feasible or trial.reward_improvement >= 0.0)
        ):
            return LineSearchResult(fraction, k + 1, trial)
        fraction *= decay
    return LineSearchResult(0.0, 0, trial)
