"""The N-sample action-noise check (SAC-NCMP) equals a brute-force loop over cars and samples."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safenav_envs
from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.maps import PolampMap
from safenav_envs.polamp.risk import ActionNoiseRisk, violation_fraction
from safenav_envs.polamp.simulator import PolampSimulator

# one wall across the world at x = 20 m (0.4 m thick, 30 m long)
WALL = PolampMap(
    name="wall",
    bounds=(0.0, 0.0, 40.0, 40.0),
    obstacles=np.array([[20.0, 20.0, math.pi / 2, 0.4, 30.0]]),
)
SIM = PolampSimulator(PolampConfig(), WALL)


def _wall_poses() -> np.ndarray:
    """Cars facing the wall at 3.55 to 4 m of their rear axle (the nose 3.5 m ahead of it), some moving fast, some turning."""
    gaps = np.array([3.55, 3.6, 3.65, 3.7, 3.85, 3.9, 3.95, 4.0])
    heading = np.array([0.0, 0.1, -0.2, 0.0, 0.1, 0.0, 0.0, -0.1])
    speed = np.array([0.0, 1.0, 2.0, 1.5, 0.5, 1.0, 2.0, 1.5])
    steer = np.array([0.0, 0.2, -0.3, 0.0, 0.1, 0.0, 0.0, 0.4])
    return np.stack([19.8 - gaps, np.full(8, 20.0), heading, speed, steer], axis=1)


def _brute_force(states: np.ndarray, actions: np.ndarray, noise: np.ndarray, violation: str):
    """The check one car and one sample at a time, through the one-car simulator forms."""
    out = np.zeros(len(states))
    for i, state in enumerate(states):
        bad = 0
        for eps in noise[i]:
            accel, steer = (min(max(float(v), -1.0), 1.0) for v in actions[i] + eps)
            ahead = SIM.step_one(tuple(state.tolist()), accel, steer)  # type: ignore[arg-type]
            sensing = SIM.sense(np.array([ahead]))
            if violation == "cost":
                bad += bool(sensing.clearance[0] <= SIM.config.task.safety_radius)
            else:
                bad += bool(sensing.collision[0])
        out[i] = bad / noise.shape[1]
    return out


@pytest.mark.parametrize("violation", ["cost", "collision"])
def test_fraction_next_to_a_wall_equals_a_brute_force_loop(violation: str) -> None:
    rng = np.random.default_rng(3)
    states = _wall_poses()
    actions = rng.uniform(-1.0, 1.0, (len(states), 2))
    noise = rng.standard_normal((len(states), 32, 2))
    fast = violation_fraction(SIM, states, actions, noise, violation=violation)  # type: ignore[arg-type]
    np.testing.assert_array_equal(fast, _brute_force(states, actions, noise, violation))
    # the wall is close enough that some cars violate and far enough that some do not
    assert fast.max() > 0.0 and fast.min() < 1.0


def test_full_throttle_into_the_wall_violates_and_braking_away_does_not() -> None:
    states = np.array([[18.0, 20.0, 0.0, 2.7, 0.0], [10.0, 20.0, math.pi, 0.0, 0.0]])
    noise = np.zeros((2, 4, 2))
    frac = violation_fraction(SIM, states, np.array([[1.0, 0.0], [0.0, 0.0]]), noise)
    np.testing.assert_array_equal(frac, [1.0, 0.0])


@settings(max_examples=20)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 5),
    samples=st.integers(1, 9),
    scale=st.floats(0.0, 2.0),
)
def test_fraction_is_a_count_over_samples(seed: int, n: int, samples: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    states = np.column_stack(
        [
            rng.uniform(14.0, 19.0, n),
            rng.uniform(8.0, 32.0, n),
            rng.uniform(-math.pi, math.pi, n),
            rng.uniform(-1.0, 2.7, n),
            rng.uniform(-0.5, 0.5, n),
        ]
    )
    actions = rng.uniform(-1.0, 1.0, (n, 2))
    noise = rng.standard_normal((n, samples, 2)) * scale
    frac = violation_fraction(SIM, states, actions, noise)
    assert frac.shape == (n,)
    assert np.all((frac >= 0.0) & (frac <= 1.0))
    np.testing.assert_allclose(frac * samples, np.round(frac * samples), atol=1e-9)
    # the same noise for every sample is the one noisy action's own verdict
    same = violation_fraction(SIM, states, actions, np.repeat(noise[:, :1], samples, axis=1))
    single = violation_fraction(SIM, states, actions, noise[:, :1])
    np.testing.assert_array_equal(same, single)
    # samples are independent: the fraction of the concatenation is the mean of the halves
    both = violation_fraction(SIM, states, actions, np.concatenate([noise, noise[:, ::-1]], 1))
    np.testing.assert_allclose(both, frac)


def test_bad_shapes_name_the_argument() -> None:
    states = _wall_poses()[:2]
    with pytest.raises(ValueError, match="actions"):
        violation_fraction(SIM, states, np.zeros((3, 2)), np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="noise"):
        violation_fraction(SIM, states, np.zeros((2, 2)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="violation"):
        violation_fraction(SIM, states, np.zeros((2, 2)), np.zeros((2, 1, 2)), violation="x")  # type: ignore[arg-type]


def test_wrapper_reports_the_check_of_the_stepped_actions() -> None:
    envs = ActionNoiseRisk(
        safenav_envs.make_vector_env("SafeNav/PolampLevel1-v0", 3), samples=16, seed=0
    )
    plain = safenav_envs.make_vector_env("SafeNav/PolampLevel1-v0", 3)
    envs.reset(seed=5)
    plain.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1.0, 1.0, (3, 2)).astype(np.float32)
        states = envs.unwrapped.states  # type: ignore[attr-defined]
        replay = np.random.default_rng(0)
        replay.bit_generator.state = envs.rng.bit_generator.state
        noise = replay.standard_normal((3, 16, 2))
        want = violation_fraction(envs.sim, states, action, noise)
        obs, reward, _, _, info = envs.step(action)
        obs_p, reward_p, _, _, info_p = plain.step(action)
        # the wrapped env steps exactly like the plain one; the env's cost moves to cost_env
        np.testing.assert_array_equal(obs["observation"], obs_p["observation"])
        np.testing.assert_array_equal(reward, reward_p)
        np.testing.assert_array_equal(info["cost_env"], info_p["cost"])
        mask = info["_cost"]
        np.testing.assert_array_equal(info["risk_fraction"], np.where(mask, want, 0.0))
        np.testing.assert_array_equal(info["cost"], info["risk_fraction"])


def test_wrapper_unsafe_signal_thresholds_the_fraction() -> None:
    envs = ActionNoiseRisk(
        safenav_envs.make_vector_env("SafeNav/PolampLevel1-v0", 2),
        samples=8,
        signal="unsafe",
        unsafe_above=0.3,
        seed=1,
    )
    envs.reset(seed=0)
    for _ in range(40):
        _, _, _, _, info = envs.step(np.ones((2, 2), np.float32))
        np.testing.assert_array_equal(info["cost"], (info["risk_fraction"] > 0.3) * 1.0)


def test_wrapper_refuses_mujoco_and_bad_options() -> None:
    with pytest.raises(ValueError, match="POLAMP"):
        ActionNoiseRisk(gym.make_vec("SafeNav/SweepGoal-v0", num_envs=1))
    polamp = safenav_envs.make_vector_env("SafeNav/PolampLevel1-v0", 1)
    for kwargs, name in (({"samples": 0}, "samples"), ({"unsafe_above": 2.0}, "unsafe_above")):
        with pytest.raises(ValueError, match=name):
            ActionNoiseRisk(polamp, **kwargs)  # type: ignore[arg-type]
