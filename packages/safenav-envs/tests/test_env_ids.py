"""Every registered id and every variant: gymnasium's checker, the single env against the native
vector env step for step, the step limit of each variant, and the deprecated ids."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from env_rollouts import compare
from gymnasium.utils.env_checker import check_env

import safenav_envs
from safenav_envs.polamp.config import AUTHORS_MAX_EPISODE_STEPS, DEFAULT_MAX_EPISODE_STEPS

L1 = "SafeNav/PolampLevel1-v0"
CASES = [(i, v) for i in safenav_envs.registered_ids() for v in safenav_envs.env_variants(i)]
OLD_IDS = sorted(safenav_envs.deprecated_ids())


def test_ids_and_variants() -> None:
    assert safenav_envs.registered_ids() == [
        "SafeNav/PolampLevel1-v0",
        "SafeNav/PolampLevel2-v0",
        "SafeNav/PointGoal-v0",
        "SafeNav/CarGoal-v0",
        "SafeNav/DoggoGoal-v0",
        "SafeNav/SweepGoal-v0",
    ]
    assert safenav_envs.env_variants("SafeNav/PolampLevel1-v0") == (
        "paper",
        "agile",
        "authors",
        "authors-speed-rule",
        "authors-kinematics",
        "authors-routes",
        "authors-rewind",
    )
    assert safenav_envs.env_variants("SafeNav/PolampLevel2-v0") == ("paper", "agile")
    assert safenav_envs.env_variants("SafeNav/PointGoal-v0") == ("paper",)
    assert len(OLD_IDS) == 7 and safenav_envs.env_variants(OLD_IDS[0]) == ()
    assert [safenav_envs.env_family(i) for i, _ in CASES].count("polamp") == 9
    assert {safenav_envs.env_family(i) for i in OLD_IDS} == {"polamp"}
    with pytest.raises(ValueError, match="unknown env id 'SafeNav/Nope-v0'; valid: SafeNav/Polamp"):
        safenav_envs.env_family("SafeNav/Nope-v0")


@pytest.mark.parametrize(("env_id", "variant"), CASES)
def test_check_env_passes_without_warnings(env_id: str, variant: str) -> None:
    env = gym.make(env_id, variant=variant)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=safenav_envs.env_family(env_id) != "polamp")
    # the Goal tasks' observations are unbounded (positions, velocities): gymnasium says so
    unbounded = "A Box observation space m"
    assert [str(w.message) for w in caught if unbounded not in str(w.message)] == []
    env.close()


@pytest.mark.parametrize(("env_id", "variant"), CASES)
def test_same_seed_same_rollout(env_id: str, variant: str) -> None:
    a, b = gym.make(env_id, variant=variant), gym.make(env_id, variant=variant)
    rng = np.random.default_rng(5)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    for key in oa:
        np.testing.assert_array_equal(oa[key], ob[key])
    for _ in range(150):
        act = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        for key in ra[0]:
            np.testing.assert_array_equal(ra[0][key], rb[0][key])
        assert ra[1:] == rb[1:]
        if ra[2] or ra[3]:
            a.reset()
            b.reset()
    goals = {
        tuple(gym.make(env_id, variant=variant).reset(seed=s)[0]["desired_goal"])
        for s in (11, 12, 13)
    }
    assert len(goals) > 1  # other seeds draw other tasks


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize(("env_id", "variant"), CASES)
def test_single_env_equals_vector_env(env_id: str, variant: str, n: int) -> None:
    episodes, _ = compare(env_id, n, seed=3, steps=60, limit=25, variant=variant)
    assert episodes >= n  # autoresets were exercised


@pytest.mark.parametrize(("env_id", "variant"), CASES)
def test_step_limit_follows_the_variant(env_id: str, variant: str) -> None:
    if safenav_envs.env_family(env_id) == "safety-gym":
        expected = 600
    elif variant.startswith("authors"):
        expected = AUTHORS_MAX_EPISODE_STEPS
    else:
        expected = DEFAULT_MAX_EPISODE_STEPS[int(env_id[len("SafeNav/PolampLevel")])]
    assert safenav_envs.episode_limit(env_id, variant=variant) == expected
    env = gym.make(env_id, variant=variant)
    assert env.spec is not None and env.spec.max_episode_steps == expected
    venv = safenav_envs.make_vector_env(env_id, 2, variant=variant)
    assert venv.spec is not None and venv.spec.max_episode_steps == expected
    assert venv.unwrapped.max_episode_steps == expected  # type: ignore[attr-defined]
    # gymnasium's own max_episode_steps shortens it (single env) or sets it (vector env)
    assert gym.make(env_id, variant=variant, max_episode_steps=7).spec.max_episode_steps == 7  # type: ignore[union-attr]
    assert safenav_envs.episode_limit(env_id, variant=variant, max_episode_steps=7) == 7


@pytest.mark.parametrize("old_id", OLD_IDS)
def test_deprecated_id_warns_and_is_its_variant(old_id: str) -> None:
    new_id, variant = safenav_envs.deprecated_ids()[old_id]
    replacement = f'gymnasium.make("{new_id}", variant="{variant}")'
    with pytest.warns(
        DeprecationWarning, match=replacement.replace("(", r"\(").replace(")", r"\)")
    ):
        old = gym.make(old_id)
    with pytest.warns(DeprecationWarning, match=f'variant="{variant}"'):
        old_vec = gym.make_vec(old_id, 2, vectorization_mode="vector_entry_point")
    new = gym.make(new_id, variant=variant)
    new_vec = safenav_envs.make_vector_env(new_id, 2, variant=variant)
    assert old.spec is not None and new.spec is not None and old_vec.spec is not None
    limit = safenav_envs.episode_limit(new_id, variant=variant)
    assert old.spec.max_episode_steps == new.spec.max_episode_steps == limit
    assert old_vec.spec.max_episode_steps == limit == safenav_envs.episode_limit(old_id)
    for a, b in ((old, new), (old_vec, new_vec)):
        u: Any = a.unwrapped
        assert u.config == b.unwrapped.config  # type: ignore[attr-defined]
        assert u.validation_tasks() == b.unwrapped.validation_tasks()  # type: ignore[attr-defined]
        assert u.setup.train == b.unwrapped.setup.train  # type: ignore[attr-defined]
        obs_a, _ = a.reset(seed=4)
        obs_b, _ = b.reset(seed=4)
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
        rng = np.random.default_rng(0)
        for _ in range(30):
            action = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
            out_a, out_b = a.step(action), b.step(action)
            for key in obs_a:
                np.testing.assert_array_equal(out_a[0][key], out_b[0][key])
            for x, y in zip(out_a[1:4], out_b[1:4], strict=True):
                np.testing.assert_array_equal(x, y)
            for key in ("cost", "collision", "is_success", "clearance"):
                np.testing.assert_array_equal(out_a[4][key], out_b[4][key])


def test_bad_variants_are_named() -> None:
    with pytest.raises(ValueError, match="variant must be one of paper, agile, authors"):
        gym.make("SafeNav/PolampLevel1-v0", variant="v2")
    with pytest.raises(ValueError, match=r"variant 'authors' exists for level\(s\) \[1\] only"):
        gym.make("SafeNav/PolampLevel2-v0", variant="authors")
    with pytest.raises(ValueError, match="dataset='paper' contradicts variant 'authors'"):
        gym.make("SafeNav/PolampLevel1-v0", variant="authors", dataset="paper")
    with pytest.raises(ValueError, match="variant must be one of paper; got 'agile'"):
        gym.make("SafeNav/SweepGoal-v0", variant="agile")
    with pytest.raises(ValueError, match="variant must be one of paper; got 'agile'"):
        safenav_envs.make_vector_env("SafeNav/SweepGoal-v0", 2, variant="agile")
    with pytest.raises(ValueError, match="variant must be one of paper"):
        safenav_envs.episode_limit("SafeNav/PointGoal-v0", variant="x")
    with pytest.raises(ValueError, match="takes no variant"):
        safenav_envs.episode_limit("SafeNav/PolampLevel1Authors-v2", variant="paper")


def test_only_the_rewind_variant_lets_a_collision_go_on() -> None:
    """The contract's one exception: ``authors-rewind`` does not end an episode on a collision."""
    from safenav_envs.polamp.variants import VARIANTS

    assert [v.name for v in VARIANTS.values() if not v.collision_ends_episode] == ["authors-rewind"]
    for v in VARIANTS.values():  # the flag says what the variant's config does
        config = gym.make(L1, variant=v.name).unwrapped.config  # type: ignore[attr-defined]
        assert v.collision_ends_episode == (config.task.collision_rewind is None)
    for variant in ("authors-kinematics", "authors-rewind"):
        venv = safenav_envs.make_vector_env(L1, 3, variant=variant)
        venv.reset(seed=7)
        act = np.tile(np.array([[1.0, 0.3]], dtype=np.float32), (3, 1))
        for _ in range(250):
            _, reward, term, _, info = venv.step(act)
            if info["collision"].any():
                break
        hit = info["collision"]
        assert hit.any() and np.all(reward[hit] == -100.0)
        if variant == "authors-rewind":
            assert not term[hit].any()
        else:
            assert term[hit].all()
