"""The trainer on our own batched SafeNav envs (skipped where safenav-envs is not installed)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from safe_sac_testenvs import quiet_trainer_config

from safe_sac import EnvDims, SACLag, SACLagConfig
from safe_sac.trainer import OffPolicyTrainer


# POLAMP is left out only for test time (it takes ~1 min here under load); benchmarks use it.
@pytest.mark.parametrize("env_id", ["SafeNav/PointGoal-v0"])
def test_trainer_runs_on_native_vector_env(tmp_path: Path, env_id: str) -> None:
    pytest.importorskip("safenav_envs")
    import gymnasium as gym

    envs = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    cfg = quiet_trainer_config(
        tmp_path,
        total_env_steps=2_600,
        learning_starts=400,
        log_interval=500,
        eval_max_tasks=1,
        buffer_capacity=10_000,
    )

    def make(dims: EnvDims, seed: int) -> SACLag:
        return SACLag(dims, SACLagConfig(hidden_sizes=(16,), batch_size=32), seed=seed)

    trainer = OffPolicyTrainer(envs, make, cfg, eval_env=gym.make(env_id))
    result = trainer.train()
    assert trainer.dims.goal_dim == trainer.dims.obs_dim > 0
    assert result.updates > 0 and result.final_eval is not None
    assert len(trainer.buffer) == trainer.env_steps
    with (result.run_dir / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert "train/q_cost" in rows[-1] and rows[-1]["train/q_cost"] != ""
