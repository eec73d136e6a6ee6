"""The env knowledge an app asks of the env package: family, goal-frame layout, episode picture,
scripted demonstrations."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import safenav_envs
from safenav_envs import GoalFrameLayout

L1 = "SafeNav/PolampLevel1-v0"
PNG = b"\x89PNG\r\n\x1a\n"


def test_family_of_ids_and_of_made_envs() -> None:
    assert safenav_envs.FAMILIES == ("polamp", "safety-gym")
    assert safenav_envs.env_family(L1) == "polamp"
    assert safenav_envs.env_family("SafeNav/PolampLevel1Authors-v2") == "polamp"
    assert safenav_envs.env_family("SafeNav/DoggoGoal-v0") == "safety-gym"
    assert safenav_envs.env_family(gym.make(L1, variant="agile")) == "polamp"
    assert safenav_envs.env_family(safenav_envs.make_vector_env(L1, 2)) == "polamp"
    sweep = safenav_envs.make_vector_env("SafeNav/SweepGoal-v0", 2)
    assert safenav_envs.env_family(sweep) == "safety-gym"
    with pytest.raises(ValueError, match="CartPoleEnv is not a SafeNav env"):
        safenav_envs.env_family(gym.make("CartPole-v1"))


def test_goal_frame_layout_is_plain_data_for_the_goal_frame_features() -> None:
    # the fields of safe_sac.GoalFrameSpec, which is built with GoalFrameSpec(**layout.as_dict())
    names = [f.name for f in dataclasses.fields(GoalFrameLayout)]
    assert names == [
        "xy",
        "heading",
        "heading_scale",
        "offset_scale",
        "relative_heading",
        "axis_ratio",
    ]
    # POLAMP: 39 beams then x, y, θ/π, v, γ; positions normalized by half the 40 m world
    assert safenav_envs.goal_frame_layout(L1) == GoalFrameLayout(
        xy=(39, 40),
        heading=(41,),
        heading_scale=math.pi,
        offset_scale=2.0,
        relative_heading=True,
        axis_ratio=(1.0, 1.0),
    )
    # the authors' map is 36 m × 41 m: y is rescaled to x's unit
    authors = safenav_envs.goal_frame_layout(L1, variant="authors-kinematics")
    assert authors.offset_scale == pytest.approx(1.8)
    assert authors.axis_ratio == pytest.approx((1.0, 41.0 / 36.0))
    # Goal tasks: xy in m then (cos θ, sin θ); sweep has no heading
    point = safenav_envs.goal_frame_layout("SafeNav/PointGoal-v0")
    assert point.as_dict() == {
        "xy": (0, 1),
        "heading": (2, 3),
        "heading_scale": 1.0,
        "offset_scale": 1.0,
        "relative_heading": False,
        "axis_ratio": (1.0, 1.0),
    }
    assert safenav_envs.goal_frame_layout("SafeNav/SweepGoal-v0").heading == ()


def _episode(env: gym.Env[Any, Any], steps: int) -> np.ndarray:
    obs, _ = env.reset(seed=0, options={"task": env.unwrapped.validation_tasks()[0]})  # type: ignore[attr-defined]
    states = [obs["observation"]]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        action[0] = abs(action[0])
        obs, _, terminated, truncated, _ = env.step(action)
        states.append(obs["observation"])
        if terminated or truncated:
            break
    return np.stack(states)


@pytest.mark.parametrize("env_id", [L1, "SafeNav/PointGoal-v0", "SafeNav/SweepGoal-v0"])
def test_plot_trajectory_writes_a_png(env_id: str, tmp_path: Path) -> None:
    from matplotlib.image import imread

    env = gym.make(env_id)
    states = _episode(env, 20)
    idx = np.array([0, len(states) // 2])
    subgoals = (states[idx], np.full_like(states[idx], 0.05))
    out = safenav_envs.plot_trajectory(
        env, states, subgoals, title="episode", path=tmp_path / "ep.png"
    )
    assert out == tmp_path / "ep.png" and out.read_bytes()[:8] == PNG
    image = imread(out)
    assert image.ndim == 3 and len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 20
    # without subgoals: another picture of the same episode
    bare = safenav_envs.plot_trajectory(env, states, title="episode", path=tmp_path / "bare.png")
    assert bare.read_bytes() != out.read_bytes()
    # the same inputs give the same picture
    again = safenav_envs.plot_trajectory(
        env, states, subgoals, title="episode", path=tmp_path / "again.png"
    )
    assert again.read_bytes() == out.read_bytes()


def test_scripted_demonstrations_are_seeded_successes() -> None:
    calls: list[int] = []
    demos, failed = safenav_envs.scripted_demonstrations(
        L1, 2, 1.5, seed=3, on_episode=lambda: calls.append(1)
    )
    assert len(demos) == 2 and failed >= 0 and len(calls) == 2
    for ep in demos:
        assert ep.success and ep.terminated and not ep.collisions.any()
        assert len(ep.observations) == len(ep.actions) + 1 <= 300 + 1
    again, _ = safenav_envs.scripted_demonstrations(L1, 2, 1.5, seed=3)
    for a, b in zip(demos, again, strict=True):
        assert a.task == b.task
        np.testing.assert_array_equal(a.actions, b.actions)
    other, _ = safenav_envs.scripted_demonstrations(L1, 2, 1.5, seed=4)
    assert [ep.task for ep in other] != [ep.task for ep in demos]
    # the variant's env drives its own tasks
    authors, _ = safenav_envs.scripted_demonstrations(
        L1, 1, 1.5, seed=3, variant="authors-kinematics"
    )
    train = gym.make(L1, variant="authors-kinematics").unwrapped.train_tasks()  # type: ignore[attr-defined]
    assert authors[0].task in train and authors[0].success


def test_scripted_demonstrations_say_what_is_wrong() -> None:
    with pytest.raises(ValueError, match="SafeNav/SweepGoal-v0 is not a POLAMP env of a shipped"):
        safenav_envs.scripted_demonstrations("SafeNav/SweepGoal-v0", 2, 1.5, seed=0)
    with pytest.raises(ValueError, match="episodes must be an integer >= 0, got -1"):
        safenav_envs.scripted_demonstrations(L1, -1, 1.5, seed=0)
    with pytest.raises(ValueError, match="speed must be a finite number > 0 m/s, got 0.0"):
        safenav_envs.scripted_demonstrations(L1, 1, 0.0, seed=0)
    from safenav_envs.polamp.dataset import PolampTask
    from safenav_envs.polamp.maps import PolampMap

    world = PolampMap(
        name="one box",
        bounds=(0.0, 0.0, 40.0, 40.0),
        obstacles=np.array([[30.0, 30.0, 0.0, 2.0, 2.0]]),
    )
    task = PolampTask(start=(5.0, 5.0, 0.0), goal=(20.0, 5.0, 0.0))
    with pytest.raises(ValueError, match="is not a POLAMP env of a shipped level"):
        safenav_envs.scripted_demonstrations(L1, 1, 1.5, seed=0, world=world, tasks=[task])
