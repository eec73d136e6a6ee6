"""safenav_core.episodes: one episode loop, checked on a scripted env with known outcomes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from safenav_core.episodes import info_value, run_episode, run_episodes


class ScriptedEnv:
    """A Gymnasium-API env (no gymnasium needed) playing task (length, outcome, cost steps);
    outcome 'success' | 'collision' | 'timeout' | 'never' ('never' does not end by itself)."""

    def __init__(self) -> None:
        self.resets: list[tuple[int | None, Any]] = []

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        self.resets.append((seed, options))
        self.task = (options or {}).get("task", (3, "success", 1))
        self.t = 0
        return np.array([0.0], np.float32), {"reset": True}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        length, outcome, cost_steps = self.task
        self.t += 1
        end = self.t >= length and outcome != "never"
        info: dict[str, Any] = {
            "cost": np.float32(1.0) if self.t <= cost_steps else 0.0,
            "collision": end and outcome == "collision",
            "is_success": np.array([end and outcome == "success"]),
        }
        reward = -100.0 if info["collision"] else -1.0 + 0.1 * float(action[0])
        obs = np.array([self.t], np.float32)
        return obs, reward, end and outcome != "timeout", end and outcome == "timeout", info


def test_a_successful_episode_is_recorded_step_by_step() -> None:
    env = ScriptedEnv()
    rec = run_episode(env, lambda obs: np.array([0.5]), seed=7, options={"task": (4, "success", 2)})
    assert env.resets == [(7, {"task": (4, "success", 2)})]
    assert rec.length == 4 and len(rec.observations) == 5 and len(rec.states) == 5
    assert [float(o[0]) for o in rec.observations] == [0, 1, 2, 3, 4]
    assert rec.rewards == (-0.95,) * 4 and rec.total_reward == pytest.approx(-3.8)
    assert rec.costs == (1.0, 1.0, 0.0, 0.0) and rec.cost_steps == 2 and rec.total_cost == 2.0
    assert rec.terminated and not rec.truncated and rec.reached and rec.success
    assert not rec.collision and rec.reset_info == {"reset": True}


def test_a_collision_is_no_success_even_when_the_env_says_so() -> None:
    class Both(ScriptedEnv):
        def step(self, action: np.ndarray) -> Any:
            obs, _, _, _, info = super().step(action)
            return obs, -100.0, True, False, {**info, "collision": True, "is_success": True}

    rec = run_episode(Both(), lambda obs: np.array([0.0]))
    assert rec.reached and rec.collision and not rec.success and rec.length == 1


def test_max_steps_cuts_an_episode_as_truncated() -> None:
    rec = run_episode(
        ScriptedEnv(), lambda obs: np.zeros(1), options={"task": (1, "never", 0)}, max_steps=5
    )
    assert rec.length == 5 and rec.truncated and not rec.terminated and not rec.success
    with pytest.raises(ValueError, match="max_steps"):
        run_episode(ScriptedEnv(), lambda obs: np.zeros(1), max_steps=0)


def test_observe_records_what_the_caller_reads_after_each_step() -> None:
    env = ScriptedEnv()
    rec = run_episode(env, lambda obs: np.zeros(1), observe=lambda obs: env.t)
    assert rec.states == (0, 1, 2, 3)


def test_run_episodes_pairs_seeds_with_options() -> None:
    env = ScriptedEnv()
    tasks = [{"task": (2, "collision", 0)}, {"task": (3, "timeout", 3)}]
    recs = run_episodes(env, lambda obs: np.zeros(1), seeds=[10, 11], options=tasks)
    assert [seed for seed, _ in env.resets] == [10, 11]
    assert [r.collision for r in recs] == [True, False] and recs[1].truncated
    with pytest.raises(ValueError, match="one entry per seed"):
        run_episodes(env, lambda obs: np.zeros(1), seeds=[1, 2], options=tasks[:1])


@given(
    length=st.integers(1, 30),
    cost_steps=st.integers(0, 30),
    outcome=st.sampled_from(["success", "collision", "timeout"]),
)
def test_records_agree_with_the_script(length: int, cost_steps: int, outcome: str) -> None:
    rec = run_episode(
        ScriptedEnv(), lambda obs: np.zeros(1), options={"task": (length, outcome, cost_steps)}
    )
    assert rec.length == length
    assert rec.cost_steps == min(cost_steps, length)
    assert rec.success == (outcome == "success") and rec.collision == (outcome == "collision")
    assert rec.truncated == (outcome == "timeout") and rec.terminated == (outcome != "timeout")


def test_info_value_reads_scalars_arrays_and_absent_keys() -> None:
    info = {"a": np.array([2.5]), "b": True, "c": None, "d": np.float32(0.5)}
    assert info_value(info, "a") == 2.5 and info_value(info, "b") == 1.0
    assert info_value(info, "c", 3.0) == 3.0 and info_value(info, "missing") == 0.0
    assert info_value(info, "d") == 0.5
