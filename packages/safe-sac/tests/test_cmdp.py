"""A one-step CMDP with a known constrained optimum: SAC-Lag binds the limit, SAC violates it.

Reward a, cost max(0, a)², limit d = 0.09 ⇒ a* = 0.3, λ* = 1/(2·0.3) ≈ 1.67 (see
safe_sac.toy). The three λ rules are checked, with schedules fast enough for a test (K = 4 env
steps, lr 0.02 for 'per_step'; 200-step epochs, lr 0.1 for 'per_epoch'; the same epochs and
gains K_p = 0.5, K_i = 1 for 'pid').
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from safe_sac_testenvs import BANDIT_RUN, quiet_trainer_config

from safe_sac import SAC, EnvDims, SACConfig, SACLag, SACLagConfig
from safe_sac.toy import BANDIT_LEARNER, QuadraticCostBandit
from safe_sac.trainer import OffPolicyTrainer

LIMIT = 0.09
COMMON = BANDIT_LEARNER


def run(tmp_path: Path, name: str, make: Any, steps: int) -> OffPolicyTrainer:
    envs = gym.vector.SyncVectorEnv([QuadraticCostBandit for _ in range(4)])
    cfg = quiet_trainer_config(
        tmp_path,
        **BANDIT_RUN,
        total_env_steps=steps,
        epoch_env_steps=200,
        run_name=name,
        buffer_capacity=20_000,
    )
    trainer = OffPolicyTrainer(envs, make, cfg, eval_env=QuadraticCostBandit())
    trainer.train()
    return trainer


def deterministic_action(trainer: OffPolicyTrainer) -> float:
    return float(trainer.learner.act(np.zeros((1, 1)), np.zeros((1, 0)), deterministic=True)[0, 0])


def test_known_optimum() -> None:
    a, lam = QuadraticCostBandit().constrained_optimum(LIMIT)
    assert a == pytest.approx(0.3) and lam == pytest.approx(1 / 0.6)


@pytest.mark.parametrize(
    "rule",
    [
        {"lambda_rule": "per_step", "lambda_interval_steps": 4, "lambda_lr": 0.02},
        {"lambda_rule": "per_epoch", "lambda_lr": 0.1},
        {"lambda_rule": "pid", "lambda_pid": (0.5, 1.0, 0.0)},
    ],
    ids=["per_step", "per_epoch", "pid"],
)
def test_sac_lag_converges_to_the_constrained_optimum(tmp_path: Path, rule: dict[str, Any]) -> None:
    def make(dims: EnvDims, seed: int) -> SACLag:
        return SACLag(
            dims, SACLagConfig(**COMMON, cost_limit=LIMIT, limit_horizon=1, **rule), seed=seed
        )

    trainer = run(tmp_path, str(rule["lambda_rule"]), make, 5000)
    a_star, lam_star = QuadraticCostBandit().constrained_optimum(LIMIT)
    action = deterministic_action(trainer)
    assert abs(action - a_star) < 0.07
    actions = trainer.learner.act(np.zeros((2000, 1)), np.zeros((2000, 0)))  # the stochastic policy
    mean_cost = float(np.mean(np.maximum(actions, 0.0) ** 2))
    assert mean_cost <= 1.25 * LIMIT
    lam = float(trainer.learner.constraint.value)  # type: ignore[attr-defined]
    assert 0.6 * lam_star < lam < 1.6 * lam_star


def test_plain_sac_violates_the_limit(tmp_path: Path) -> None:
    trainer = run(
        tmp_path, "sac", lambda dims, seed: SAC(dims, SACConfig(**COMMON), seed=seed), 2000
    )
    action = deterministic_action(trainer)
    assert action > 0.8
    assert action**2 > 5 * LIMIT
