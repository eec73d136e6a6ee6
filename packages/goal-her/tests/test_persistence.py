"""save/load: exact round trip and clear errors for truncated or foreign files."""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from goal_her_strategies import (
    ACTION_DIM,
    OBS_DIM,
    TOY_FUNCTIONS,
    make_episode,
    toy_buffer,
)
from hypothesis import given
from hypothesis import strategies as st

from goal_her import HerReplayBuffer


def make(seed: int, episodes: list[int]) -> HerReplayBuffer:
    rng = np.random.default_rng(seed)
    buf = toy_buffer(50, 12)
    for ep, steps in enumerate(episodes):
        buf.add_episode(**make_episode(ep, steps, rng))
    return buf


def load(path: Path) -> HerReplayBuffer:
    return HerReplayBuffer.load(path, **TOY_FUNCTIONS)


@given(
    episodes=st.lists(st.integers(1, 12), min_size=1, max_size=10),
    seed=st.integers(0, 1000),
)
def test_round_trip_restores_the_same_future_samples(
    tmp_path_factory: pytest.TempPathFactory, episodes: list[int], seed: int
) -> None:
    path = tmp_path_factory.mktemp("buf") / "buffer.npz"
    buf = make(seed, episodes)
    buf.save(path)
    loaded = load(path)
    assert (len(loaded), loaded.num_states, loaded.num_episodes) == (
        len(buf),
        buf.num_states,
        buf.num_episodes,
    )
    n = min(len(buf), 16)
    a, b = buf.sample(n, np.random.default_rng(seed)), loaded.sample(n, np.random.default_rng(seed))
    for field in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))
    # both go on the same way: adding an episode to each gives the same buffer
    rng = np.random.default_rng(seed)
    ep = make_episode(5000, 12, rng)
    for target in (buf, loaded):
        target.add_episode(**ep)
    np.testing.assert_array_equal(
        buf.sample_states(32, np.random.default_rng(1)),
        loaded.sample_states(32, np.random.default_rng(1)),
    )


def test_truncated_file_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "buffer.npz"
    make(0, [5, 6]).save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="not a readable (goal-her buffer|npz) file"):
        load(path)


def test_foreign_npz_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "other.npz"
    np.savez(path, weights=np.zeros(3))
    with pytest.raises(ValueError, match="no __metadata__"):
        load(path)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        load(tmp_path / "nope.npz")


def test_not_a_zip_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "junk.npz"
    path.write_text("hello")
    with pytest.raises(ValueError, match="not a readable (goal-her buffer|npz) file"):
        load(path)


def _rewrite(path: Path, **changes: object) -> None:
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    meta = json.loads(str(contents["__metadata__"]))
    for key, value in changes.items():
        if key in meta:
            meta[key] = value
        else:
            contents[key] = value  # type: ignore[assignment]
    contents["__metadata__"] = np.array(json.dumps(meta))
    with open(path, "wb") as f:
        np.savez(f, **contents)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"version": 99}, "unsupported goal-her format version 99"),
        ({"format": "something-else"}, "format tag missing"),
        ({"obs": np.zeros((50, OBS_DIM + 1), np.float32)}, "array 'obs' has shape"),
        (
            {"step": np.zeros((50, ACTION_DIM + 2), np.float64)},
            "array 'step' has shape .* dtype float64",
        ),
        ({"step": np.full((50, ACTION_DIM + 2), np.nan, np.float32)}, "array 'step' contains NaN"),
        ({"flags": np.zeros(50, np.uint8)}, "transition flags disagree"),
        ({"n_transitions": 12345}, "stored counts disagree"),
        ({"extra": np.zeros(2)}, "unexpected arrays"),
    ],
)
def test_tampered_file_is_a_clear_error(
    tmp_path: Path, changes: dict[str, object], message: str
) -> None:
    path = tmp_path / "buffer.npz"
    make(0, [5, 6]).save(path)
    _rewrite(path, **changes)
    with pytest.raises(ValueError, match=message):
        load(path)


def test_file_holds_no_pickled_objects(tmp_path: Path) -> None:
    path = tmp_path / "buffer.npz"
    make(0, [3]).save(path)
    with zipfile.ZipFile(path) as zf:
        for name in zf.namelist():
            header = zf.read(name)[:128]
            assert b"'descr': '|O'" not in header
    with np.load(path, allow_pickle=False) as data:  # would raise on object arrays
        for key in data.files:
            _ = data[key]


def _as_version_1(path: Path, staged: int) -> None:
    """Rewrite a saved buffer as goal-her's format 1 wrote it: one env's staging area, with
    ``staged`` steps of a running episode in it."""
    with np.load(path, allow_pickle=False) as data:
        contents = {k: data[k] for k in data.files}
    meta = json.loads(str(contents["__metadata__"]))
    steps, d, a, g = (
        meta["max_episode_steps"],
        meta["obs_dim"],
        meta["action_dim"],
        meta["goal_dim"],
    )
    contents.update(
        stage_obs=np.zeros((1, steps + 1, d), np.float32),
        stage_action=np.zeros((1, steps, a), np.float32),
        stage_reward=np.zeros((1, steps), np.float32),
        stage_cost=np.zeros((1, steps), np.float32),
        stage_collision=np.zeros((1, steps), bool),
        stage_goal=np.zeros((1, g), np.float32),
        stage_len=np.array([staged], np.int64),
    )
    contents["__metadata__"] = np.array(json.dumps({**meta, "version": 1, "n_envs": 1}))
    with open(path, "wb") as f:
        np.savez(f, **contents)


def test_a_version_1_file_loads_when_nothing_was_staged(tmp_path: Path) -> None:
    path = tmp_path / "buffer.npz"
    buf = make(3, [4, 7, 2])
    buf.save(path)
    _as_version_1(path, staged=0)
    loaded = load(path)
    a, b = buf.sample(8, np.random.default_rng(0)), loaded.sample(8, np.random.default_rng(0))
    for field in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))
    _as_version_1(path, staged=3)
    with pytest.raises(ValueError, match="1 running episode"):
        load(path)


def test_a_version_2_file_has_no_staging(tmp_path: Path) -> None:
    path = tmp_path / "buffer.npz"
    make(0, [3]).save(path)
    with np.load(path, allow_pickle=False) as data:
        assert not [k for k in data.files if k.startswith("stage_")]
        assert "n_envs" not in json.loads(str(data["__metadata__"]))
