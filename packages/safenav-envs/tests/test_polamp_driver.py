"""The scripted POLAMP driver: route geometry, pure-pursuit actions, whole driven episodes."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.polamp.config import authors_config
from safenav_envs.polamp.dataset import level_spec
from safenav_envs.polamp.driver import ROUTE_DEFAULTS, drive_task, pure_pursuit, route, route_for
from safenav_envs.polamp.env import PolampEnv

V2 = {"id": "SafeNav/PolampLevel1-v0", "variant": "authors-kinematics"}


def _turn(task: object) -> bool:
    start, goal = task.start, task.goal  # type: ignore[attr-defined]
    return abs(math.degrees(math.remainder(goal[2] - start[2], 2 * math.pi))) > 45.0


def test_a_speed_above_the_limit_drives_as_the_limit() -> None:
    cfg, path = authors_config(), np.array([[0.0, 0.0], [5.0, 1.0], [9.0, 4.0]])
    state = np.array([0.0, 0.0, 0.1, 2.7, 0.05])
    capped = pure_pursuit(state, path, cfg, 3.5, 2.78)
    assert capped.tolist() == pure_pursuit(state, path, cfg, 3.5).tolist()


def test_the_authors_motion_law_steers_for_the_course_theta_plus_gamma() -> None:
    """On a straight path, a course already along it needs γ = 0 (wheel back) under the
    authors' law, while the bicycle's law, which looks along θ, turns the wheel further."""
    line = np.array([[0.0, 0.0], [20.0, 0.0]])
    along = np.array([0.0, 0.0, -0.2, 1.0, 0.2])  # heading −0.2, wheel +0.2: course 0
    assert pure_pursuit(along, line, authors_config(kinematics="authors"), 3.5, 1.0)[1] == -1.0
    assert pure_pursuit(along, line, authors_config(), 3.5, 1.0)[1] == 1.0


@settings(max_examples=80, deadline=None)
@given(
    task_index=st.integers(0, 49),
    offset=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    theta=st.floats(-math.pi, math.pi),
    v=st.floats(-2.0, 2.78),
    gamma=st.floats(-0.78, 0.78),
    speed=st.none() | st.floats(0.1, 5.0),
)
def test_pure_pursuit_actions_are_finite_and_inside_the_box(
    task_index: int,
    offset: tuple[float, float],
    theta: float,
    v: float,
    gamma: float,
    speed: float | None,
) -> None:
    env = PolampEnv(1, dataset="authors")
    task = env.validation_tasks()[task_index]
    path = route_for(env, task)
    x, y = task.start[0] + offset[0], task.start[1] + offset[1]
    for cfg in (authors_config(), authors_config(kinematics="authors")):
        action = pure_pursuit(np.array([x, y, theta, v, gamma]), path, cfg, speed=speed)
        assert action.shape == (2,) and action.dtype == np.float32
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)


@pytest.mark.parametrize("dataset", ["paper", "authors"])
def test_routes_run_from_the_start_past_the_goal(dataset: str) -> None:
    spec = level_spec(1, dataset)
    env = PolampEnv(1, dataset=dataset)
    for task in env.validation_tasks()[:10]:
        path = route(task, spec, *ROUTE_DEFAULTS[dataset])
        assert path.shape[1] == 2 and np.allclose(path[0], task.start[:2])
        goal = np.asarray(task.goal[:2])
        i = int(np.argmin(np.linalg.norm(path - goal, axis=1)))
        assert np.allclose(path[i], goal) and i == len(path) - 2  # then 5 m beyond it
        assert math.isclose(float(np.linalg.norm(path[-1] - goal)), 5.0)
        np.testing.assert_array_equal(path, route_for(env, task))


def test_the_driver_makes_the_authors_turns_at_1_5_m_s_and_the_episode_adds_up() -> None:
    env = gym.make(V2["id"], variant=V2["variant"])
    tasks = [t for t in env.unwrapped.validation_tasks() if _turn(t)][:4]  # type: ignore[attr-defined]
    assert len(tasks) == 4
    for task in tasks:
        ep = drive_task(env, task, speed=1.5)
        T = len(ep.actions)
        assert ep.success and ep.terminated and not ep.truncated and not ep.collisions.any()
        assert len(ep.observations) == T + 1 and ep.states.shape == (T + 1, 5)
        assert ep.rewards.shape == ep.costs.shape == ep.collisions.shape == (T,)
        np.testing.assert_allclose(ep.states[0, :3], task.start)
        assert ep.states[:, 3].max() <= 1.5 + 1e-9  # the target speed, not the car's 2.78
        # replaying the actions from the same reset gives the same episode
        obs, _ = env.reset(seed=0, options={"task": task})
        np.testing.assert_array_equal(obs["observation"], ep.observations[0]["observation"])
        for t, action in enumerate(ep.actions):
            obs, reward, *_ = env.step(action)
            assert reward == ep.rewards[t]
            np.testing.assert_array_equal(obs["observation"], ep.observations[t + 1]["observation"])


def test_an_env_without_a_time_limit_is_cut_at_max_steps() -> None:
    env = PolampEnv(1, dataset="authors")  # v0: no TimeLimit
    task = env.validation_tasks()[0]
    ep = drive_task(env, task, speed=0.1, max_steps=5)  # too slow to arrive in 5 steps
    assert len(ep.actions) == 5 and ep.truncated and not ep.terminated and not ep.success


def test_bad_input_is_refused_with_the_value_named() -> None:
    env = gym.make(V2["id"], variant=V2["variant"])
    task = env.unwrapped.validation_tasks()[0]  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="speed must be a finite number > 0 m/s.*-1.0"):
        drive_task(env, task, speed=-1.0)
    with pytest.raises(ValueError, match="max_steps must be an integer >= 1, got 0"):
        drive_task(env, task, max_steps=0)
    with pytest.raises(ValueError, match="drive_task needs a POLAMP env, got "):
        drive_task(gym.make("SafeNav/SweepGoal-v0"), task)
    custom = PolampEnv(None, world=env.unwrapped.world, tasks=[task])  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="custom world"):
        route_for(custom, task)
