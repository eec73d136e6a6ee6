"""Shared core (rewards, info access) and the episode plot, as the POLAMP env uses them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safenav_envs.core import info_field, sparse_reward
from safenav_envs.plotting import plot_episode
from safenav_envs.polamp.dataset import validation_tasks
from safenav_envs.polamp.maps import load_builtin_map
from safenav_envs.polamp.plot import plot_polamp


@given(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=1, max_size=20))
def test_sparse_reward(flags: list[tuple[bool, bool]]) -> None:
    success, collision = np.array(flags).T
    r = sparse_reward(success, collision)
    assert r.dtype == np.float32
    for s, c, v in zip(success, collision, r, strict=True):
        assert v == (-100.0 if c else 0.0 if s else -1.0)


def test_info_field_forms() -> None:
    np.testing.assert_array_equal(info_field({"c": np.array([1, 0])}, "c", 2), [1, 0])
    np.testing.assert_array_equal(info_field([{"c": 1}, {"c": 0}], "c", 2), [1, 0])
    np.testing.assert_array_equal(info_field(np.array([{"c": 1}, {"c": 0}]), "c", 2), [1, 0])
    np.testing.assert_array_equal(info_field({"c": True}, "c", 3), [True] * 3)
    np.testing.assert_array_equal(info_field(None, "c", 2, default=False), [False, False])
    np.testing.assert_array_equal(info_field([{}, {}], "c", 2, default=0.0), [0.0, 0.0])
    with pytest.raises(KeyError):
        info_field({}, "c", 2)
    with pytest.raises(ValueError, match="entries"):
        info_field({"c": np.zeros(3)}, "c", 2)
    with pytest.raises(ValueError, match="transitions"):
        info_field([{"c": 1}] * 3, "c", 2)


def test_plot_episode_writes_png_for_both_halves(tmp_path: Path) -> None:
    path = tmp_path / "scene.png"
    fig = plot_episode(
        bounds=(-2, -2, 2, 2),
        circles=[[0.5, 0.5, 0.2], [-1.0, 0.3, 0.2]],
        rectangles=[[0.0, -1.0, 0.3, 0.2, 0.8]],
        safety_margin=0.1,
        start=(-1.5, -1.5),
        goal=(1.2, 1.2),
        goal_tolerance=0.3,
        trajectory=np.linspace([-1.5, -1.5], [1.2, 1.2], 30),
        robot_radius=0.1,
        subgoals=[[0.0, 0.0]],
        subgoal_scales=[[0.2, 0.1]],
        path=path,
    )
    assert path.stat().st_size > 5000 and fig.axes
    with pytest.raises(ValueError, match="bounds"):
        plot_episode(bounds=(0, 0, -1, 1))
    with pytest.raises(ValueError, match="subgoal_scales"):
        plot_episode(bounds=(0, 0, 1, 1), subgoals=[[0.5, 0.5]], subgoal_scales=[[0.1, 0.1]] * 2)


def test_plot_polamp_episode_with_subgoals(tmp_path: Path) -> None:
    task = validation_tasks(2)[0]
    traj = np.linspace(task.start, task.goal, 50)
    path = tmp_path / "polamp.png"
    plot_polamp(
        load_builtin_map("corridors"),
        task=task,
        trajectory=traj,
        subgoals=traj[[15, 30], :3],
        subgoal_scales=[[1.0, 0.5], [0.6, 0.6]],
        path=path,
    )
    assert path.stat().st_size > 5000
