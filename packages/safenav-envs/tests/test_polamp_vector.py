"""The natively batched POLAMP vector env equals N single envs, step for step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from env_rollouts import compare
from gymnasium.vector import AutoresetMode
from hypothesis import given, settings
from hypothesis import strategies as st

from safenav_envs.polamp.vector import PolampVectorEnv

L1 = "SafeNav/PolampLevel1-v0"


@settings(max_examples=4)
@given(n=st.integers(1, 6), seed=st.integers(0, 10_000), level=st.sampled_from([1, 2]))
def test_batched_env_equals_n_single_envs(n: int, seed: int, level: int) -> None:
    episodes, _ = compare(f"SafeNav/PolampLevel{level}-v0", n, seed, steps=60, limit=25)
    assert episodes > 0  # autoresets were exercised


def test_batched_env_equals_single_envs_with_default_limit() -> None:
    episodes, _ = compare("SafeNav/PolampLevel1-v0", 4, 11, steps=350, limit=None)
    assert episodes >= 4


@pytest.mark.parametrize("variant", ["authors-speed-rule", "authors-kinematics"])
def test_authors_variant_batched_equals_single_envs(variant: str) -> None:
    episodes, _ = compare(L1, 3, 5, steps=120, limit=None, variant=variant)
    assert episodes > 0


def test_rewind_variant_batched_equals_single_envs() -> None:
    """Collisions rewind (no termination) the same way in the batched and the single env."""
    episodes, collisions = compare(
        L1, 3, 7, steps=250, limit=None, full_speed=True, variant="authors-rewind"
    )
    # every car hits a wall within 250 full-speed steps, and no collision ends an episode
    assert collisions >= 3 and episodes < collisions


def test_vector_env_metadata_spaces_and_autoreset() -> None:
    venv = gym.make_vec("SafeNav/PolampLevel2-v0", num_envs=3)
    assert isinstance(venv.unwrapped, PolampVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.unwrapped.max_episode_steps == 600  # type: ignore[attr-defined]
    obs, _ = venv.reset(seed=0)
    assert obs["observation"].shape == (3, 44) and obs["observation"].dtype == np.float32
    # full right lock drives every car into a wall: all terminate with −100, then reset with 0
    act = np.tile(np.array([[1.0, -1.0]], dtype=np.float32), (3, 1))
    ended = np.zeros(3, dtype=bool)
    collided = np.zeros(3, dtype=bool)
    for _ in range(200):
        obs, rew, term, trunc, info = venv.step(act)
        # the step after an episode's end is its reset: reward 0, not done, reset observation
        assert np.all(rew[ended] == 0.0) and not term[ended].any() and not trunc[ended].any()
        assert np.all(obs["observation"][ended, -2:] == 0.0)  # at rest, wheels straight
        ended = term | trunc
        assert np.all(rew[info["collision"]] == -100.0) and np.all(term[info["collision"]])
        collided |= info["collision"]
        if collided.all():
            break
    else:
        pytest.fail("some car never collided")


def test_reset_mask_resets_only_the_masked_envs() -> None:
    venv = PolampVectorEnv(4, level=1)
    venv.reset(seed=5)
    for _ in range(5):
        venv.step(np.tile(np.array([[0.5, 0.0]], dtype=np.float32), (4, 1)))
    before = venv.states
    mask = np.array([True, False, True, False])
    _, info = venv.reset(options={"reset_mask": mask})
    after = venv.states
    np.testing.assert_array_equal(after[~mask], before[~mask])
    assert np.all(after[mask, 3] == 0.0)
    np.testing.assert_array_equal(info["_cost"], mask)
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.ones(3, dtype=bool)})


def test_vector_env_bad_input() -> None:
    venv = PolampVectorEnv(2, level=1)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="num_envs"):
        PolampVectorEnv(0)
    assert len(venv.validation_tasks()) == 50
