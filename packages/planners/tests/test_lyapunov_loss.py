"""The Lyapunov loss, term by term, on a hand-made batch with linear V and Q_V (torch only)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from planners.lyapunov.networks import (  # noqa: E402
    LyapunovBatch,
    LyapunovLossConfig,
    TwinLyapunov,
    lyapunov_actor_loss,
    lyapunov_loss,
)


def linear(weights: list[float], bias: float) -> torch.nn.Linear:
    layer = torch.nn.Linear(len(weights), 1)
    with torch.no_grad():
        layer.weight.copy_(torch.tensor([weights]))
        layer.bias.fill_(bias)
    return layer


def hand_nets() -> TwinLyapunov:
    """V(s) = s₀ + 2 s₁ + 0.5 and Q_V(s, a) = s₀ − s₁ + 3 a, the sink at the origin."""
    return TwinLyapunov(linear([1.0, 2.0], 0.5), linear([1.0, -1.0, 3.0], 0.0), torch.zeros(2))


def hand_batch(q_value: list[float] | None = None) -> LyapunovBatch:
    return LyapunovBatch(
        obs=torch.tensor([[1.0, 0.0], [0.0, 0.05], [-2.0, 1.0]]),
        action=torch.tensor([[0.1], [0.0], [-1.0]]),
        next_obs=torch.tensor([[0.5, 0.0], [0.0, 0.0], [-1.0, 0.5]]),
        q_value=torch.tensor(q_value or [-3.0, -1.0, -2.0]),
    )


# By hand: V(s) = [1.5, 0.6, 0.5], V(s') = [1.0, 0.5, 0.5], Q_V(s, a) = [1.3, −0.05, −6];
# weights (Q − min) / (max − min) = [0, 1, 0.5].
CONFIG = LyapunovLossConfig(upper_bound=1.0, lie_upper=0.2, position_dims=2)
EXPECTED = {
    # mean of (1.3 − 1)², (−0.05 − 0.5)², (−6 − 0.5)²
    "q_fit": (0.09 + 0.3025 + 42.25) / 3,
    # V(s) − V(s') = [0.5, 0.1, 0]; targets min(‖pos‖₁, 0.2) = [0.2, 0.05, 0.2];
    # |differences| = [0.3, 0.05, 0.2], weighted [0, 0.05, 0.1]
    "lie_derivative": 0.15 / 3,
    "sink": 0.5,  # |V(0)|
    # V(s) over 1 by [0.5, 0, 0]; V(s') inside [0, 1]; Q_V by [0.3, 0.05, 6] (0.05 and 6 below 0)
    "bound": 0.5 / 3 + 0.0 + 6.35 / 3,
}


def test_each_term_equals_its_hand_value() -> None:
    losses = lyapunov_loss(hand_nets(), hand_batch(), CONFIG)
    assert set(losses) == {"total", "q_fit", "lie_derivative", "sink", "bound"}
    for name, value in EXPECTED.items():
        assert losses[name].item() == pytest.approx(value, rel=1e-5), name
    assert losses["total"].item() == pytest.approx(sum(EXPECTED.values()), rel=1e-5)


def test_the_decrease_is_asked_of_v_s_minus_v_next() -> None:
    """Swapping s and s' (a flipped sign of the decrease) changes the Lie term: with
    V(s') − V(s) = [−0.5, −0.1, 0] it would be mean([0, 0.15, 0.1])."""
    b = hand_batch()
    swapped = LyapunovBatch(b.next_obs, b.action, b.obs, b.q_value)
    assert lyapunov_loss(hand_nets(), b, CONFIG)["lie_derivative"].item() == pytest.approx(0.05)
    # the targets follow s' now: min(‖pos‖₁, 0.2) = [0.2, 0, 0.2] against [−0.5, −0.1, 0]
    got = lyapunov_loss(hand_nets(), swapped, CONFIG)["lie_derivative"].item()
    assert got == pytest.approx((0 * 0.7 + 1 * 0.1 + 0.5 * 0.2) / 3, rel=1e-5)


def test_the_lie_target_takes_each_rows_position_columns() -> None:
    """With one position column the targets are min(|s₀|, 0.2) = [0.2, 0, 0.2] per row (the
    authors' bug took the first two batch *rows* instead): |[0.3, 0.1, 0.2]| weighted."""
    config = LyapunovLossConfig(upper_bound=1.0, lie_upper=0.2, position_dims=1)
    got = lyapunov_loss(hand_nets(), hand_batch(), config)["lie_derivative"].item()
    assert got == pytest.approx((0 * 0.3 + 1 * 0.1 + 0.5 * 0.2) / 3, rel=1e-5)


def test_equal_critic_values_weigh_every_transition_alike() -> None:
    got = lyapunov_loss(hand_nets(), hand_batch([2.0, 2.0, 2.0]), CONFIG)["lie_derivative"]
    assert got.item() == pytest.approx((0.3 + 0.05 + 0.2) / 3, rel=1e-5)


def test_q_v_fits_v_next_without_moving_v() -> None:
    nets = hand_nets()
    lyapunov_loss(nets, hand_batch(), CONFIG)["q_fit"].backward()
    assert all(p.grad is None for p in nets.value.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in nets.q_value.parameters())


def test_the_sink_term_vanishes_where_v_is_zero_at_the_sink() -> None:
    nets = TwinLyapunov(linear([1.0, 2.0], 0.0), linear([1.0, -1.0, 3.0], 0.0), torch.zeros(2))
    assert lyapunov_loss(nets, hand_batch(), CONFIG)["sink"].item() == 0.0


def test_the_actor_adds_the_lyapunov_term_once_q_is_low_enough() -> None:
    q, q_v = torch.tensor([1.0, 3.0]), torch.tensor([0.5, 1.5])  # −mean Q = −2, mean Q_V = 1
    on = lyapunov_actor_loss(q, q_v, coefficient=0.2, q_sigma=None)
    assert on["total"].item() == pytest.approx(-2.0 + 0.2 * 1.0)
    assert on["lyapunov_on"].item() == 1.0
    gated = lyapunov_actor_loss(q, q_v, coefficient=0.2, q_sigma=-3.0)  # −2 is not < −3
    assert gated["total"].item() == pytest.approx(-2.0)
    assert gated["lyapunov_on"].item() == 0.0
    assert lyapunov_actor_loss(q, q_v, 0.2, q_sigma=0.0)["total"].item() == pytest.approx(-1.8)


def test_mlp_twins_are_seeded_by_their_generator() -> None:
    make = lambda seed: TwinLyapunov.mlp(  # noqa: E731
        4, 2, (8, 8), torch.zeros(4), torch.Generator().manual_seed(seed)
    )
    a, b, c = make(0), make(0), make(1)
    x = torch.ones(3, 4)
    assert torch.equal(a.v(x), b.v(x)) and not torch.equal(a.v(x), c.v(x))
    assert a.q(x, torch.ones(3, 2)).shape == (3,)
