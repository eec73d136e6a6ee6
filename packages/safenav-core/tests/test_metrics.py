"""safenav_core.metrics: the paper's metrics, by hand and as properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from safenav_core.metrics import EpisodeMetrics, EpisodeOutcome, mean, summarize


@st.composite
def outcomes(draw: st.DrawFn) -> EpisodeOutcome:
    """An episode as the episode loop can produce it: a success never collided, cost steps are
    at most the length."""
    length = draw(st.integers(1, 500))
    collision = draw(st.booleans())
    success = not collision and draw(st.booleans())
    finite = st.floats(-1e4, 1e4, allow_nan=False)
    return EpisodeOutcome(
        success=success,
        collision=collision,
        length=length,
        cost_steps=draw(st.integers(0, length)),
        total_reward=draw(finite),
        total_cost=draw(st.floats(0, 1e4)),
    )


def test_metrics_by_hand() -> None:
    eps = [
        EpisodeOutcome(True, False, 4, 1, -4.0, 1.0),
        EpisodeOutcome(True, False, 6, 3, -6.0, 3.0),
        EpisodeOutcome(False, True, 2, 2, -101.0, 2.0),
        EpisodeOutcome(False, False, 5, 0, -5.0, 0.0),
    ]
    m = summarize(eps)
    assert (m.success_rate, m.collision_rate) == (0.5, 0.25) and m.percent() == (50.0, 25.0)
    assert m.mtsc == 2.0 and m.ttr == 5.0  # (1 + 3) / 2 and (4 + 6) / 2: successes only
    assert m.mean_return == -29.0 and m.mean_cost == 1.5 and m.mean_length == 4.25
    assert m.episodes == 4
    assert m.metrics()["eval/mtsc"] == 2.0 and m.metrics("x/")["x/episodes"] == 4.0


def test_no_success_leaves_mtsc_and_ttr_undefined() -> None:
    m = summarize([EpisodeOutcome(False, True, 3, 1)])
    assert m.success_rate == 0.0 and m.collision_rate == 1.0
    assert math.isnan(m.mtsc) and math.isnan(m.ttr) and math.isnan(m.mean_return)
    with pytest.raises(ValueError, match="at least one episode"):
        summarize([])
    assert math.isnan(mean([]))


@given(st.lists(outcomes(), min_size=1, max_size=60))
def test_summarize_is_numpys_mean_of_each_column(eps: list[EpisodeOutcome]) -> None:
    m = summarize(iter(eps))  # any iterable
    won = [e for e in eps if e.success]
    assert m.success_rate == float(np.mean([float(e.success) for e in eps]))
    assert m.mean_return == float(np.mean([e.total_reward for e in eps]))
    assert m.mean_cost == float(np.mean([e.total_cost for e in eps]))
    if won:
        assert m.mtsc == float(np.mean([float(e.cost_steps) for e in won]))
        assert m.ttr == float(np.mean([float(e.length) for e in won]))


@given(st.lists(outcomes(), min_size=1, max_size=60))
def test_rates_and_success_only_metrics(eps: list[EpisodeOutcome]) -> None:
    m = summarize(eps)
    assert isinstance(m, EpisodeMetrics) and m.episodes == len(eps)
    assert 0.0 <= m.success_rate <= 1.0 and 0.0 <= m.collision_rate <= 1.0
    assert m.success_rate + m.collision_rate <= 1.0 + 1e-12  # a success never collided
    n_won = sum(e.success for e in eps)
    assert m.success_rate * len(eps) == pytest.approx(n_won)
    assert math.isnan(m.mtsc) == (n_won == 0) == math.isnan(m.ttr)
    if n_won:
        assert 0.0 <= m.mtsc <= m.ttr  # cost steps are steps
        lengths = [e.length for e in eps if e.success]
        assert min(lengths) - 1e-9 <= m.ttr <= max(lengths) + 1e-9
    # only successful episodes enter MTSC and TTR: adding a failure changes neither
    more = summarize([*eps, EpisodeOutcome(False, True, 999, 999, 0.0, 0.0)])
    assert (more.mtsc == m.mtsc or n_won == 0) and (more.ttr == m.ttr or n_won == 0)
    assert more.success_rate <= m.success_rate and more.collision_rate >= m.collision_rate


@given(st.lists(outcomes(), min_size=1, max_size=30), st.randoms(use_true_random=False))
def test_rates_do_not_depend_on_the_order(eps: list[EpisodeOutcome], rnd) -> None:  # type: ignore[no-untyped-def]
    shuffled = list(eps)
    rnd.shuffle(shuffled)
    a, b = summarize(eps), summarize(shuffled)
    assert (a.success_rate, a.collision_rate, a.episodes) == (
        b.success_rate,
        b.collision_rate,
        b.episodes,
    )
