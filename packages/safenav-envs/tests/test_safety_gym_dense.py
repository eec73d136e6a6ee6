"""The dense Goal reward (``reward="dense"``): Safety-Gym's progress-plus-bonus reward on the
single and the vector env, and what ``compute_reward`` can relabel with it."""

from __future__ import annotations

import os
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (also set in conftest)

import gymnasium as gym
import numpy as np
import pytest
from env_rollouts import compare
from gymnasium.utils.env_checker import check_env
from hypothesis import given
from hypothesis import strategies as st
from safety_gym_strategies import IDS

import safenav_envs
from safenav_envs.safety_gym import GoalTask, SafetyGoalEnv
from safenav_envs.safety_gym.env import (
    DENSE_GOAL_BONUS,
    DENSE_PROGRESS_SCALE,
    dense_reward,
    goal_distance,
)


def _xy_distance(obs: dict[str, np.ndarray]) -> float:
    d = obs["achieved_goal"][0:2].astype(np.float64) - obs["desired_goal"][0:2]
    return float(np.hypot(d[0], d[1]))


@pytest.mark.parametrize("env_id", IDS)
def test_dense_reward_is_progress_towards_the_goal(env_id: str) -> None:
    env = gym.make(env_id, reward="dense")
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(4)
    previous = _xy_distance(obs)
    dense_seen = False
    for _ in range(80):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        now = _xy_distance(obs)
        expected = DENSE_PROGRESS_SCALE * (previous - now) + DENSE_GOAL_BONUS * info["is_success"]
        assert reward == pytest.approx(expected, abs=1e-6)
        dense_seen |= reward not in (-1.0, 0.0, -100.0)
        previous = now
        if terminated or truncated:
            obs, _ = env.reset()
            previous = _xy_distance(obs)
    assert dense_seen
    env.close()


def test_dense_step_reward_equals_compute_reward() -> None:
    env = SafetyGoalEnv("point", reward="dense")
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(200):
        before = obs["achieved_goal"]
        obs, reward, terminated, _, info = env.step(rng.uniform(-1, 1, 2))
        relabel = {**info, "previous_achieved_goal": before}
        assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], relabel) == reward
        if terminated:
            obs, _ = env.reset()


def test_dense_success_gets_the_bonus_and_collision_no_penalty() -> None:
    env = SafetyGoalEnv("sweep", reward="dense")
    hazards = env.scene.sample_task(np.random.default_rng(0)).hazards
    obs, _ = env.reset(options={"task": GoalTask.make(hazards, (-1.0, -1.0), 0.0, (-0.75, -1.0))})
    d0 = _xy_distance(obs)
    obs, reward, terminated, _, info = env.step(np.zeros(2))
    assert info["is_success"] and terminated
    assert reward == pytest.approx(DENSE_GOAL_BONUS + d0 - _xy_distance(obs), abs=1e-6)
    # relabelled to a far goal, the same transition earns only its (negative) progress
    far = obs["desired_goal"].copy()
    far[0:2] = (1.5, 1.5)
    relabelled = env.compute_reward(
        obs["achieved_goal"],
        far,
        {"collision": False, "previous_achieved_goal": obs["achieved_goal"]},
    )
    assert relabelled == 0.0
    # a collision: progress only, no −100
    coll = env.compute_reward(
        np.stack([obs["achieved_goal"]] * 2),
        np.stack([obs["desired_goal"]] * 2),
        {"collision": np.array([True, False]), "previous_achieved_goal": np.stack([far, far])},
    )
    assert coll[0] == pytest.approx(coll[1] - DENSE_GOAL_BONUS) and coll[0] > -100.0


def test_dense_compute_reward_needs_the_previous_goal() -> None:
    env = SafetyGoalEnv("point", reward="dense")
    obs, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="previous_achieved_goal"):
        env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
    with pytest.raises(ValueError, match="previous_achieved_goal"):
        env.compute_reward(
            np.stack([obs["achieved_goal"]] * 3),
            np.stack([obs["desired_goal"]] * 3),
            {"previous_achieved_goal": np.zeros((2, obs["achieved_goal"].size))},
        )
    # one dict per transition (SB3's form)
    rows = [{"collision": False, "previous_achieved_goal": obs["achieved_goal"]}] * 2
    out = env.compute_reward(
        np.stack([obs["achieved_goal"]] * 2), np.stack([obs["desired_goal"]] * 2), rows
    )
    np.testing.assert_array_equal(out, [0.0, 0.0])


@pytest.mark.parametrize("bad", ["Dense", "shaped", ""])
def test_bad_reward_option_names_it(bad: str) -> None:
    with pytest.raises(ValueError, match="reward must be one of sparse, dense"):
        gym.make("SafeNav/PointGoal-v0", reward=bad)
    with pytest.raises(ValueError, match="reward must be one of"):
        safenav_envs.make_vector_env("SafeNav/PointGoal-v0", 2, reward=bad)


def test_default_stays_sparse() -> None:
    env = gym.make("SafeNav/CarGoal-v0")
    env.reset(seed=1)
    _, reward, *_ = env.step(np.zeros(2, np.float32))
    assert reward == -1.0


@pytest.mark.parametrize("env_id", ["SafeNav/PointGoal-v0", "SafeNav/DoggoGoal-v0"])
def test_dense_vector_env_equals_single_envs(env_id: str) -> None:
    episodes, _ = compare(env_id, 3, seed=5, steps=120, limit=30, reward="dense")
    assert episodes >= 3  # the distance is reset with each autoreset


def test_dense_env_passes_the_checker() -> None:
    env = gym.make("SafeNav/SweepGoal-v0", reward="dense")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    unbounded = "A Box observation space m"  # the Goal tasks' observations are unbounded
    assert [str(w.message) for w in caught if unbounded not in str(w.message)] == []


@given(
    st.lists(st.floats(0.0, 10.0, allow_nan=False), min_size=2, max_size=50),
    st.booleans(),
)
def test_dense_return_telescopes(distances: list[float], reached: bool) -> None:
    """An episode's dense return is d_0 − d_T (plus the bonus if it ends at the goal)."""
    d = np.asarray(distances)
    success = np.zeros(len(d) - 1, bool)
    success[-1] = reached
    total = float(dense_reward(d[:-1], d[1:], success).astype(np.float64).sum())
    expected = DENSE_PROGRESS_SCALE * (d[0] - d[-1]) + DENSE_GOAL_BONUS * reached
    assert total == pytest.approx(expected, abs=1e-4 * len(d))


def test_goal_distance_is_xy_only() -> None:
    a = np.zeros((2, 5))
    b = np.ones((2, 5))
    b[1, 0:2] = 0.0
    np.testing.assert_allclose(goal_distance(a, b), [np.sqrt(2.0), 0.0])
