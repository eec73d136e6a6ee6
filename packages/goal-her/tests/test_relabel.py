"""Statistical and property tests of goal relabelling."""

from __future__ import annotations

import numpy as np
from goal_her_strategies import (
    make_episode,
    toy_buffer,
)
from hypothesis import given
from hypothesis import strategies as st

from goal_her import HerReplayBuffer, RelabelFractions


def filled_buffer(relabel: RelabelFractions, seed: int = 0) -> HerReplayBuffer:
    rng = np.random.default_rng(seed)
    buf = toy_buffer(8000, 30, relabel=relabel)
    for ep in range(250):
        buf.add_episode(**make_episode(ep, int(rng.integers(5, 30)), rng))
    return buf


def classify(batch_obs: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    original = goal[:, 0] == -1
    same_later = (goal[:, 0] == batch_obs[:, 0]) & (goal[:, 1] > batch_obs[:, 1])
    return original, same_later


@given(
    fractions=st.tuples(st.integers(0, 10), st.integers(0, 10), st.integers(0, 10)).filter(
        lambda t: sum(t) > 0
    )
)
def test_relabel_fractions_are_respected(fractions: tuple[int, int, int]) -> None:
    total = sum(fractions)
    relabel = RelabelFractions(*(f / total for f in fractions))
    buf = filled_buffer(relabel)
    n = 1000
    batch = buf.sample(n, np.random.default_rng(123))
    original, same_later = classify(batch.obs, batch.goal)
    # original goals are recognisable exactly; 4 sigma binomial tolerance
    p = relabel.original
    assert abs(original.mean() - p) <= 4 * np.sqrt(max(p * (1 - p), 1e-4) / n) + 1e-9
    # future goals are a subset of "same episode, later"; random ones rarely land there
    p_fut = relabel.future
    assert same_later.mean() >= p_fut - 4 * np.sqrt(max(p_fut * (1 - p_fut), 1e-4) / n)
    assert same_later.mean() <= p_fut + relabel.random * 0.1 + 4 * np.sqrt(0.25 / n)


def test_default_fractions_are_20_40_40() -> None:
    assert RelabelFractions() == RelabelFractions(0.2, 0.4, 0.4)
    buf = filled_buffer(RelabelFractions())
    batch = buf.sample(4000, np.random.default_rng(7))
    original, same_later = classify(batch.obs, batch.goal)
    assert abs(original.mean() - 0.2) < 0.03
    assert 0.37 < same_later.mean() < 0.47


def test_future_goals_come_strictly_later_and_cover_the_final_state() -> None:
    buf = filled_buffer(RelabelFractions(0.0, 0.0, 1.0), seed=3)
    batch = buf.sample(3000, np.random.default_rng(9))
    assert np.all(batch.goal[:, 0] == batch.obs[:, 0])
    assert np.all(batch.goal[:, 1] > batch.obs[:, 1])
    # the next state (k = 1) is a possible future goal
    assert np.any(batch.goal[:, 1] == batch.obs[:, 1] + 1)


def test_random_goals_are_uniform_over_stored_states() -> None:
    rng = np.random.default_rng(0)
    buf = toy_buffer(500, 30, relabel=RelabelFractions(0, 1, 0))
    lengths = [2, 29, 9]
    for ep, steps in enumerate(lengths):
        buf.add_episode(**make_episode(ep, steps, rng))
    batch = buf.sample(len(buf), np.random.default_rng(1))
    states = buf.sample_states(20000, np.random.default_rng(2))
    for source in (batch.goal, states):
        share = np.bincount(source[:, 0].astype(int), minlength=3) / len(source)
        expected = np.array(lengths) + 1
        expected = expected / expected.sum()
        tolerance = 4 * np.sqrt(expected * (1 - expected) / len(source))
        assert np.all(np.abs(share - expected) <= tolerance + 1e-9)
