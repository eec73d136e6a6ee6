"""Example tests of goal-her: layout, parallel adding, relabelling rules and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from goal_her_strategies import (
    ACTION_DIM,
    OBS_DIM,
    compute_reward,
    compute_terminated,
    make_episode,
    toy_buffer,
)

from goal_her import Batch, HerReplayBuffer, RelabelFractions


def make_buffer(capacity: int = 100, **kwargs: object) -> HerReplayBuffer:
    kwargs.setdefault("max_episode_steps", 20)
    return HerReplayBuffer(
        capacity,
        OBS_DIM,
        ACTION_DIM,
        compute_reward=compute_reward,
        compute_terminated=compute_terminated,
        **kwargs,  # type: ignore[arg-type]
    )


def test_episode_of_t_steps_uses_t_plus_one_rows() -> None:
    rng = np.random.default_rng(0)
    buf = make_buffer()
    buf.add_episode(**make_episode(0, 7, rng))
    assert len(buf) == 7
    assert buf.num_states == 8
    assert buf.num_episodes == 1


def test_batch_is_frozen_with_named_fields() -> None:
    rng = np.random.default_rng(0)
    buf = make_buffer()
    buf.add_episode(**make_episode(0, 5, rng))
    batch = buf.sample(4, rng)
    assert isinstance(batch, Batch)
    assert [f.name for f in dataclasses.fields(batch)] == [
        "obs",
        "action",
        "reward",
        "cost",
        "next_obs",
        "goal",
        "terminated",
        "truncated",
        "discount",
    ]
    assert batch.discount is None  # one-step samples: the learner's own γ
    assert batch.obs.shape == (4, OBS_DIM) and batch.goal.shape == (4, OBS_DIM)
    assert batch.obs.dtype == np.float32 and batch.terminated.dtype == np.bool_
    with pytest.raises(dataclasses.FrozenInstanceError):
        batch.obs = batch.obs  # type: ignore[misc]


def test_next_obs_is_the_following_state_of_the_same_episode() -> None:
    rng = np.random.default_rng(1)
    buf = make_buffer()
    for ep in range(4):
        buf.add_episode(**make_episode(ep, 6, rng))
    batch = buf.sample(24, rng)
    np.testing.assert_array_equal(batch.next_obs[:, 0], batch.obs[:, 0])
    np.testing.assert_array_equal(batch.next_obs[:, 1], batch.obs[:, 1] + 1)


def test_overwrites_oldest_whole_episodes_only() -> None:
    rng = np.random.default_rng(2)
    buf = make_buffer(capacity=30, max_episode_steps=9)
    for ep in range(20):
        buf.add_episode(**make_episode(ep, 9, rng))  # 10 rows each: 3 fit
        batch = buf.sample(min(len(buf), 50), rng)
        ids = set(batch.obs[:, 0].astype(int).tolist())
        assert ids <= {ep - 2, ep - 1, ep}
        # every sampled transition is intact: its next state is from the same episode
        np.testing.assert_array_equal(batch.next_obs[:, 0], batch.obs[:, 0])
    assert buf.num_episodes == 3


def test_ring_wraps_episodes_that_do_not_fit_at_the_end() -> None:
    rng = np.random.default_rng(3)
    buf = make_buffer(capacity=25, max_episode_steps=9)
    lengths = [9, 5, 7, 9, 3, 9, 9, 1, 2, 8]
    for ep, steps in enumerate(lengths):
        buf.add_episode(**make_episode(ep, steps, rng))
        assert buf.num_states <= 25
        batch = buf.sample(len(buf), rng)
        np.testing.assert_array_equal(batch.next_obs[:, 1], batch.obs[:, 1] + 1)
        # the newest episode is always kept
        states = buf.sample_states(200, rng)
        assert ep in set(states[:, 0].astype(int).tolist())


def test_terminated_and_truncated_kept_apart() -> None:
    rng = np.random.default_rng(6)
    buf = make_buffer(relabel=RelabelFractions(1.0, 0.0, 0.0))
    ep = make_episode(0, 1, rng)
    ep["terminated"][:] = False
    ep["truncated"][:] = True
    buf.add_episode(**ep)
    batch = buf.sample(1, rng)
    assert not batch.terminated[0] and batch.truncated[0]


def test_collision_stays_terminal_with_its_reward_whatever_the_goal() -> None:
    rng = np.random.default_rng(7)
    buf = make_buffer(relabel=RelabelFractions(0.0, 0.0, 1.0))
    for ep in range(16):
        buf.add_episode(**make_episode(ep, 1, rng, collide=True))
    batch = buf.sample(16, rng)
    # the future goal is the collision state itself (reached), yet the reward stays -100
    assert np.all(batch.terminated) and np.all(batch.reward == -100.0)


def test_collision_that_did_not_end_its_episode_bootstraps() -> None:
    """An env that goes on after a collision (collisions rewind the car) stores it with
    terminated=False: the transition keeps its reward and is not terminal, whatever the goal."""
    rng = np.random.default_rng(11)
    buf = make_buffer(relabel=RelabelFractions(0.0, 0.0, 1.0))
    for ep_id in range(16):
        ep = make_episode(ep_id, 3, rng)
        ep["collision"][0] = True  # mid-episode
        ep["reward"][0] = -100.0
        buf.add_episode(**ep)
    batch = buf.sample(40, rng)
    first = batch.obs[:, 1] == 0
    assert first.any() and not batch.terminated[first].any()
    assert np.all(batch.reward[first] == -100.0)


def test_reached_relabelled_goal_terminates_with_reward_zero() -> None:
    rng = np.random.default_rng(8)
    buf = make_buffer(relabel=RelabelFractions(0.0, 0.0, 1.0))
    for ep_id in range(8):
        buf.add_episode(**make_episode(ep_id, 1, rng))
    batch = buf.sample(8, rng)
    np.testing.assert_array_equal(batch.goal, batch.next_obs)
    assert np.all(batch.reward == 0.0) and np.all(batch.terminated) and not np.any(batch.truncated)


def test_goalless_task_returns_stored_reward() -> None:
    rng = np.random.default_rng(9)
    buf = HerReplayBuffer(
        50, 3, 1, goal_dim=0, relabel=RelabelFractions(1.0, 0.0, 0.0), max_episode_steps=10
    )
    buf.add_episode(
        obs=rng.normal(size=(6, 3)),
        action=rng.normal(size=(5, 1)),
        reward=np.arange(5.0),
        cost=np.zeros(5),
        terminated=np.zeros(5, bool),
        truncated=[0, 0, 0, 0, 1],
    )
    batch = buf.sample(5, rng)
    assert batch.goal.shape == (5, 0)
    assert set(batch.reward.tolist()) <= {0.0, 1.0, 2.0, 3.0, 4.0}


def test_sample_is_reproducible_for_the_same_rng() -> None:
    rng = np.random.default_rng(10)
    buf = make_buffer()
    for ep in range(5):
        buf.add_episode(**make_episode(ep, 8, rng))
    a = buf.sample(32, np.random.default_rng(42))
    b = buf.sample(32, np.random.default_rng(42))
    for field in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))


def test_achieved_goal_fn_for_goals_smaller_than_states() -> None:
    rng = np.random.default_rng(11)

    def reward2(ach: np.ndarray, des: np.ndarray, info: dict) -> np.ndarray:
        return -np.linalg.norm(ach - des, axis=1)

    buf = toy_buffer(
        60,
        10,
        goal_dim=2,
        compute_reward=reward2,
        compute_terminated=lambda a, d, i: np.zeros(len(a), bool),
        achieved_goal_fn=lambda s: s[:, :2],
    )
    ep = make_episode(0, 6, rng)
    ep["desired_goal"] = np.zeros(2, np.float32)
    buf.add_episode(**ep)
    batch = buf.sample(6, rng)
    assert batch.goal.shape == (6, 2)
    np.testing.assert_allclose(
        batch.reward, -np.linalg.norm(batch.next_obs[:, :2] - batch.goal, axis=1), rtol=1e-6
    )


# ---------------------------------------------------------------------- bad input
def _two_steps(**overrides: object) -> dict[str, object]:
    episode: dict[str, object] = {
        "obs": np.zeros((3, OBS_DIM)),
        "action": np.zeros((2, ACTION_DIM)),
        "reward": np.zeros(2),
        "cost": np.zeros(2),
        "terminated": np.array([False, True]),
        "truncated": np.zeros(2, bool),
        "desired_goal": np.zeros(OBS_DIM),
    }
    episode.update(overrides)
    return episode


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("obs", np.zeros((3, OBS_DIM + 1)), "obs must have shape"),
        ("obs", np.zeros(3), "obs must have shape"),
        ("action", np.full((2, ACTION_DIM), np.nan), "action contains NaN"),
        ("action", np.zeros((3, ACTION_DIM)), "action must have shape"),
        ("reward", np.array([0.0, np.inf]), "reward contains NaN or inf"),
        ("cost", np.array(["a", "b"]), "cost must hold real numbers"),
        ("terminated", np.array([0.5, 0.0]), "terminated must be boolean"),
        ("truncated", np.array([2, 0]), "truncated must be 0/1"),
        ("desired_goal", np.zeros((2, 1)), "desired_goal must have shape"),
        ("desired_goal", None, "desired_goal is required"),
    ],
)
def test_add_episode_rejects_bad_input_naming_the_field(
    field: str, value: object, message: str
) -> None:
    buf = make_buffer()
    with pytest.raises(ValueError, match=message):
        buf.add_episode(**_two_steps(**{field: value}))  # type: ignore[arg-type]
    assert len(buf) == 0 and buf.num_episodes == 0
    buf.add_episode(**_two_steps())  # type: ignore[arg-type]
    assert len(buf) == 2


def test_episode_longer_than_max_steps_is_an_error() -> None:
    buf = make_buffer(max_episode_steps=2)
    buf.add_episode(**_two_steps())  # type: ignore[arg-type]
    three = _two_steps(
        obs=np.zeros((4, OBS_DIM)),
        action=np.zeros((3, ACTION_DIM)),
        reward=np.zeros(3),
        cost=np.zeros(3),
        terminated=np.array([False, False, True]),
        truncated=np.zeros(3, bool),
    )
    with pytest.raises(ValueError, match="3 steps is longer than max_episode_steps=2"):
        buf.add_episode(**three)  # type: ignore[arg-type]
    assert len(buf) == 2


def test_add_episode_with_early_termination_is_an_error() -> None:
    rng = np.random.default_rng(0)
    ep = make_episode(0, 4, rng)
    ep["terminated"][1] = True
    with pytest.raises(
        ValueError, match="boundary mismatch: terminated/truncated is set at step 1"
    ):
        make_buffer().add_episode(**ep)


def test_sampling_errors() -> None:
    rng = np.random.default_rng(0)
    buf = make_buffer()
    with pytest.raises(ValueError, match="empty buffer"):
        buf.sample(1, rng)
    with pytest.raises(ValueError, match="empty buffer"):
        buf.sample_states(1, rng)
    buf.add_episode(**make_episode(0, 3, rng))
    with pytest.raises(ValueError, match="batch_size 4 is larger than the 3 stored transitions"):
        buf.sample(4, rng)
    with pytest.raises(ValueError, match="batch_size must be an integer"):
        buf.sample(0, rng)
    with pytest.raises(ValueError, match="rng must be a numpy.random.Generator"):
        buf.sample(1, 0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("fractions", "message"),
    [
        ((0.5, 0.5, 0.5), "must sum to 1"),
        ((-0.2, 0.6, 0.6), "original must be a finite number >= 0"),
        ((0.2, float("nan"), 0.8), "random must be a finite number"),
    ],
)
def test_relabel_fractions_validated(fractions: tuple[float, float, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RelabelFractions(*fractions)


def test_constructor_validation() -> None:
    with pytest.raises(ValueError, match="capacity"):
        HerReplayBuffer(0, 3, 1)
    with pytest.raises(ValueError, match="compute_reward and compute_terminated are required"):
        HerReplayBuffer(100, 3, 1, max_episode_steps=10)
    with pytest.raises(ValueError, match="must hold at least one whole episode"):
        make_buffer(capacity=10, max_episode_steps=10)
    with pytest.raises(ValueError, match="pass achieved_goal_fn"):
        HerReplayBuffer(
            100,
            3,
            1,
            goal_dim=2,
            max_episode_steps=10,
            compute_reward=compute_reward,
            compute_terminated=compute_terminated,
        )
    with pytest.raises(ValueError, match="goal_dim is 0"):
        HerReplayBuffer(100, 3, 1, goal_dim=0, max_episode_steps=10)


def test_user_function_with_wrong_output_shape_is_reported() -> None:
    rng = np.random.default_rng(0)
    buf = toy_buffer(100, 10, compute_reward=lambda a, d, i: np.zeros(3))
    buf.add_episode(**make_episode(0, 5, rng))
    with pytest.raises(ValueError, match=r"compute_reward must return an array of shape \(5,\)"):
        buf.sample(5, rng)


def test_n_step_returns_of_a_hand_made_episode() -> None:
    """Own-goal samples of a 4-step episode that reaches its goal at its last step."""
    buf = toy_buffer(50, 10, relabel=RelabelFractions(1.0, 0.0, 0.0))
    obs = np.zeros((5, OBS_DIM), np.float32)
    obs[:, 0], obs[:, 1] = 7, np.arange(5)
    goal = obs[4].copy()
    cost = np.array([0.0, 1.0, 0.0, 1.0], np.float32)
    buf.add_episode(
        obs,
        np.zeros((4, ACTION_DIM), np.float32),
        reward=[-1, -1, -1, 0],
        cost=cost,
        terminated=[False, False, False, True],
        truncated=[False] * 4,
        desired_goal=goal,
    )
    seen = set()
    for seed in range(16):
        batch = buf.sample(4, np.random.default_rng(seed), n_step=3, gamma=0.5)
        assert batch.discount is not None
        for i in range(4):
            t = int(batch.obs[i, 1])
            seen.add(t)
            m = min(3, 4 - t)  # summed steps: up to n, or to the goal at the last step
            rewards = [-1.0 if t + k < 3 else 0.0 for k in range(m)]
            assert batch.reward[i] == pytest.approx(sum(0.5**k * r for k, r in enumerate(rewards)))
            assert batch.cost[i] == pytest.approx(sum(0.5**k * cost[t + k] for k in range(m)))
            assert batch.discount[i] == pytest.approx(0.5**m)
            assert int(batch.next_obs[i, 1]) == t + m
            assert batch.terminated[i] == (t + m == 4) and not batch.truncated[i]
        same = buf.sample(4, np.random.default_rng(seed))  # the same draws for every n_step
        np.testing.assert_array_equal(same.obs, batch.obs)
    assert seen == {0, 1, 2, 3}
    rng = np.random.default_rng(0)
    for bad in (None, 0.0, 1.5, True):
        with pytest.raises(ValueError, match="gamma must be in \\(0, 1\\] for n_step > 1"):
            buf.sample(4, rng, n_step=2, gamma=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_step must be an integer >= 1, got 0"):
        buf.sample(4, rng, n_step=0, gamma=0.9)
