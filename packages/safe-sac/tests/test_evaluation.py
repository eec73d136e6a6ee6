"""evaluate(): SR, CR, MTSC and TTR on scripted episodes with known outcomes."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safe_sac.evaluation import ActionScaler, ObsLayout, evaluate


class ScriptedEnv(gym.Env[Any, np.ndarray]):
    """Task k: (length, outcome, cost steps). outcome: 'success' | 'collision' | 'timeout'."""

    def __init__(self) -> None:
        self.TASKS = [(4, "success", 1), (6, "success", 3), (2, "collision", 2), (5, "timeout", 0)]
        box = gym.spaces.Box(-10, 10, (2,), np.float32)
        self.observation_space = gym.spaces.Dict(
            {"observation": box, "achieved_goal": box, "desired_goal": box}
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.seen_seeds: list[int | None] = []

    def validation_tasks(self) -> list[tuple[int, str, int]]:
        return list(self.TASKS)

    def _obs(self) -> dict[str, np.ndarray]:
        s = np.array([self.t, 0], np.float32)
        return {"observation": s, "achieved_goal": s, "desired_goal": np.zeros(2, np.float32)}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        self.seen_seeds.append(seed)
        assert options is not None
        self.task = options["task"]
        self.t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        length, outcome, cost_steps = self.task
        self.t += 1
        end = self.t >= length
        info = {
            "cost": 1.0 if self.t <= cost_steps else 0.0,
            "collision": end and outcome == "collision",
            "is_success": end and outcome == "success",
        }
        return self._obs(), -1.0, end and outcome != "timeout", end and outcome == "timeout", info


def test_metrics_on_known_episodes() -> None:
    env = ScriptedEnv()
    result = evaluate(lambda s, g: np.zeros((len(s), 1), np.float32), env, seed=100)
    assert result.episodes == 4
    assert result.success_rate == 0.5 and result.collision_rate == 0.25
    assert result.mtsc == pytest.approx(2.0)  # (1 + 3) / 2 successful episodes
    assert result.ttr == pytest.approx(5.0)  # (4 + 6) / 2
    assert result.mean_return == pytest.approx(-(4 + 6 + 2 + 5) / 4)
    assert result.mean_cost == pytest.approx((1 + 3 + 2 + 0) / 4)
    assert env.seen_seeds == [100, 101, 102, 103]
    metrics = result.metrics()
    assert metrics["eval/success_rate"] == 0.5 and "eval/mtsc" in metrics


def test_max_tasks_and_undefined_metrics() -> None:
    env = ScriptedEnv()
    env.TASKS = [(3, "collision", 1)]
    result = evaluate(lambda s, g: np.zeros((len(s), 1), np.float32), env)
    assert result.success_rate == 0.0 and math.isnan(result.mtsc) and math.isnan(result.ttr)
    assert evaluate(lambda s, g: np.zeros((1, 1)), ScriptedEnv(), max_tasks=2).episodes == 2


def test_layout_and_scaler() -> None:
    layout = ObsLayout.from_space(ScriptedEnv().observation_space)
    assert (layout.obs_dim, layout.goal_dim, layout.is_dict) == (2, 2, True)
    space = gym.spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32))
    scaler = ActionScaler.from_space(space)
    np.testing.assert_allclose(
        scaler.to_env(np.array([[-1.0, 1.0], [0.0, 0.0]])), [[-2.0, 1.0], [0.0, 0.5]]
    )
    with pytest.raises(ValueError, match="finite bounds"):
        ActionScaler.from_space(gym.spaces.Box(-np.inf, np.inf, (1,)))
    with pytest.raises(ValueError, match="unsupported observation space"):
        ObsLayout.from_space(gym.spaces.Discrete(3))


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-5.0, 5.0), min_size=2, max_size=2),
    st.lists(st.floats(0.1, 5.0), min_size=2, max_size=2),
    st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2),
)
def test_from_env_inverts_to_env(low: list[float], width: list[float], u: list[float]) -> None:
    lo = np.array(low)
    hi = lo + np.array(width)
    scaler = ActionScaler(lo, hi)
    env_action = (lo + np.array(u) * (hi - lo)).astype(np.float32).clip(lo, hi)
    policy = scaler.from_env(env_action)
    assert np.all(policy >= -1.0 - 1e-6) and np.all(policy <= 1.0 + 1e-6)
    np.testing.assert_allclose(scaler.to_env(policy), env_action, rtol=1e-5, atol=1e-5)


def test_from_env_rejects_actions_it_would_have_to_clip() -> None:
    scaler = ActionScaler(np.array([-2.0, 0.0]), np.array([2.0, 1.0]))
    with pytest.raises(ValueError, match=r"entry 1 \(flat\) is 1.5"):
        scaler.from_env(np.array([0.0, 1.5]))
    with pytest.raises(ValueError, match="finite"):
        scaler.from_env(np.array([np.nan, 0.5]))
    with pytest.raises(ValueError, match="end in 2 entries"):
        scaler.from_env(np.zeros(3))
