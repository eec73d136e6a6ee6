"""CPO's pure parts: conjugate gradient, the five cases against their closed forms, the line
search's acceptance rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import assume, given
from hypothesis import strategies as st

from safe_sac.cpo_math import CPOCase, Trial, conjugate_gradient, cpo_step, line_search

DELTA = 0.01
RADIUS = math.sqrt(2 * DELTA)  # ½|x|² ≤ δ with H = I


def _t(*values: float) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.float64)


@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_conjugate_gradient_solves_random_spd_systems(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n))
    m = a @ a.T + n * np.eye(n)  # symmetric positive definite, condition number moderate
    b = rng.normal(size=n)
    mt = torch.as_tensor(m)
    x = conjugate_gradient(lambda v: mt @ v, torch.as_tensor(b), iters=15, residual_tol=1e-24)
    np.testing.assert_allclose(x.numpy(), np.linalg.solve(m, b), atol=1e-6, rtol=0)


def test_conjugate_gradient_checks_iters() -> None:
    with pytest.raises(ValueError, match="iters"):
        conjugate_gradient(lambda v: v, _t(1.0), iters=0)


def _step(g: torch.Tensor, b: torch.Tensor, c: float, h: torch.Tensor | None = None):  # type: ignore[no-untyped-def]
    """cpo_step with exact H⁻¹g, H⁻¹b for a diagonal H (identity by default)."""
    h = torch.ones_like(g) if h is None else h
    v, w = g / h, b / h
    return cpo_step(g, b, v, w, float(torch.dot(v, h * v)), c, DELTA)


def _geometric(g: torch.Tensor, b: torch.Tensor, c: float, h: torch.Tensor) -> torch.Tensor:
    """The optimum of max gᵀx s.t. c + bᵀx ≤ 0, ½xᵀHx ≤ δ (H diagonal) by geometry: in
    y = H^½x the region is a ball; the TRPO point if feasible, else the point of the sphere on
    the constraint's hyperplane furthest along g."""
    root = torch.sqrt(h)
    g2, b2 = g / root, b / root
    y = RADIUS * g2 / g2.norm()
    if float(b2 @ y) + c > 0:
        nb2 = float(b2 @ b2)
        g_perp = g2 - (g2 @ b2) / nb2 * b2
        y = (-c / nb2) * b2 + math.sqrt(RADIUS**2 - c * c / nb2) * g_perp / g_perp.norm()
    return y / root


def test_case_4_no_cost_gradient_is_the_trpo_step() -> None:
    g = _t(3.0, 4.0)
    step = _step(g, _t(0.0, 0.0), c=-1.0)
    assert step.case == CPOCase.NO_COST_GRADIENT
    torch.testing.assert_close(step.direction, RADIUS * g / 5.0)


def test_case_3_whole_region_feasible_is_the_trpo_step() -> None:
    g, b = _t(1.0, 2.0), _t(1.0, 1.0)
    step = _step(g, b, c=-1.0)  # B = 2δ − c²/s = 0.02 − 1/2 < 0
    assert step.case == CPOCase.REGION_FEASIBLE and step.case.feasible
    torch.testing.assert_close(step.direction, RADIUS * g / g.norm())
    assert float(b @ step.direction) - 1.0 < 0  # and it is feasible


def test_case_2_constraint_cuts_the_region() -> None:
    g, b, c = _t(1.0, 0.5), _t(1.0, -0.3), -0.05
    step = _step(g, b, c)
    assert step.case == CPOCase.CONSTRAINT_CUTS_REGION
    expected = _geometric(g, b, c, torch.ones(2, dtype=torch.float64))
    torch.testing.assert_close(step.direction, expected)
    assert float(b @ step.direction) + c == pytest.approx(0.0, abs=1e-7)  # on the constraint
    assert float(step.direction.norm()) == pytest.approx(RADIUS)  # on the trust region
    assert step.lagrange_cost > 0


def test_case_2_with_an_inactive_constraint_takes_the_trpo_step() -> None:
    g, b, c = _t(1.0, 0.0), _t(0.0, 1.0), -0.05  # the TRPO step does not change the cost
    step = _step(g, b, c)
    assert step.case == CPOCase.CONSTRAINT_CUTS_REGION
    torch.testing.assert_close(step.direction, _t(RADIUS, 0.0))
    assert step.lagrange_cost == 0.0


def test_case_1_feasible_recovery() -> None:
    g, b, c = _t(0.3, 1.0), _t(1.0, 0.2), 0.05  # infeasible now, the hyperplane cuts the ball
    step = _step(g, b, c)
    assert step.case == CPOCase.FEASIBLE_RECOVERY and not step.case.feasible
    torch.testing.assert_close(
        step.direction, _geometric(g, b, c, torch.ones(2, dtype=torch.float64))
    )
    assert float(b @ step.direction) + c == pytest.approx(0.0, abs=1e-7)


def test_case_0_infeasible_recovery_descends_the_cost() -> None:
    g, b, c = _t(1.0, 1.0), _t(2.0, 0.0), 1.0  # c²/s = 1/4 > 2δ: no feasible point in reach
    step = _step(g, b, c)
    assert step.case == CPOCase.INFEASIBLE_RECOVERY
    torch.testing.assert_close(step.direction, _t(-RADIUS, 0.0))  # −sqrt(2δ/s) H⁻¹b


vectors = st.lists(st.floats(-2.0, 2.0, allow_nan=False), min_size=3, max_size=3)


@given(
    vectors, vectors, st.floats(-0.12, 0.12), st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3)
)
def test_dual_step_is_the_geometric_optimum(
    g_list: list[float], b_list: list[float], c: float, h_list: list[float]
) -> None:
    """Cases 1 and 2 for random g, b, c and a diagonal Fisher matrix."""
    g, b, h = _t(*g_list), _t(*b_list), _t(*h_list)
    g2, b2 = g / torch.sqrt(h), b / torch.sqrt(h)
    assume(float(b @ b) > 1e-3 and float(g2.norm()) > 1e-2)
    assume(abs(c) > 1e-4)
    s = float(b2 @ b2)
    assume(2 * DELTA - c * c / s > 1e-4)  # B > 0: the hyperplane cuts the trust region
    perp = g2 - (g2 @ b2) / s * b2
    assume(float(perp.norm()) > 1e-2 * float(g2.norm()))  # g not parallel to b
    step = _step(g, b, c, h)
    assert step.case in (CPOCase.CONSTRAINT_CUTS_REGION, CPOCase.FEASIBLE_RECOVERY)
    torch.testing.assert_close(step.direction, _geometric(g, b, c, h), atol=1e-6, rtol=1e-5)


def test_cpo_step_checks_the_kl_target() -> None:
    with pytest.raises(ValueError, match="target_kl"):
        cpo_step(_t(1.0), _t(1.0), _t(1.0), _t(1.0), 1.0, 0.0, 0.0)


# ---------------------------------------------------------------------------- line search
def test_line_search_rejects_a_kl_breaking_step() -> None:
    tried: list[float] = []

    def trial(fraction: float) -> Trial:
        tried.append(fraction)
        return Trial(kl=0.05 * fraction**2, reward_improvement=fraction, cost_increase=0.0)

    out = line_search(trial, feasible=True, cost_allowance=0.0, target_kl=0.01)
    assert out.accepted_at == 5  # 0.8⁴ = 0.4096 is the first with 0.05 f² ≤ 0.01
    assert out.fraction == pytest.approx(0.8**4)
    assert tried[:2] == [1.0, 0.8]


def test_line_search_gives_up_with_a_zero_step() -> None:
    out = line_search(
        lambda f: Trial(1.0, 1.0, 0.0), feasible=True, cost_allowance=0.0, target_kl=0.01
    )
    assert (out.fraction, out.accepted_at) == (0.0, 0)


def test_line_search_cost_allowance_and_reward_rule() -> None:
    # the cost surrogate may rise by at most the allowance
    out = line_search(
        lambda f: Trial(0.0, 1.0, 0.5 * f), feasible=True, cost_allowance=0.2, target_kl=0.01
    )
    assert out.fraction == pytest.approx(0.8**5)  # 0.5·0.8⁵ = 0.164 ≤ 0.2 < 0.5·0.8⁴
    # a feasible case needs no loss of reward surrogate; a recovery step does not
    losing = lambda f: Trial(0.0, -f, 0.0)  # noqa: E731
    assert line_search(losing, feasible=True, cost_allowance=0.0, target_kl=0.01).fraction == 0.0
    assert line_search(losing, feasible=False, cost_allowance=0.0, target_kl=0.01).fraction == 1.0
    # a non-finite measurement is never accepted
    nan = lambda f: Trial(float("nan"), 1.0, 0.0)  # noqa: E731
    assert line_search(nan, feasible=False, cost_allowance=1.0, target_kl=1.0).accepted_at == 0


def test_line_search_checks_its_settings() -> None:
    with pytest.raises(ValueError, match="decay"):
        line_search(
            lambda f: Trial(0, 0, 0), feasible=True, cost_allowance=0, target_kl=1, decay=1.0
        )
