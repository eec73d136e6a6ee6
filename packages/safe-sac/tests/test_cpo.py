"""CPO: it reaches the constrained optimum of the one-step CMDP, its update follows the reward
and, when infeasible, descends the cost, its checkpoint round-trips, and a resumed on-policy run
equals an uninterrupted one."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_testenvs import COUNTING_RUN, CountingEnv, counting_vec, quiet_trainer_config

from safe_sac.cpo import CPO
from safe_sac.cpo_config import CPOConfig
from safe_sac.learner import EnvDims
from safe_sac.onpolicy_trainer import OnPolicyTrainer
from safe_sac.rollout import Rollout
from safe_sac.toy import QuadraticCostBandit

LIMIT = 0.09  # reward a, cost max(0, a)²: a* = 0.3
SMALL = CPOConfig(hidden_sizes=(16, 16), cost_limit=LIMIT, critic_epochs=2, target_kl=0.05)
"""Small nets and a wider trust region (δ = 0.05): the bandit is solved in 20 epochs."""


def _bandit_trainer(tmp_path: Path, name: str, **fields: Any) -> OnPolicyTrainer:
    envs = gym.vector.SyncVectorEnv([QuadraticCostBandit for _ in range(50)])  # 10 steps an epoch
    cfg = quiet_trainer_config(
        tmp_path,
        **{
            "learning_starts": 0,
            "max_episode_steps": 1,
            "epoch_env_steps": 500,
            "log_interval": 500,
            "run_name": name,
            **fields,
        },
    )
    return OnPolicyTrainer(envs, lambda dims, seed: CPO(dims, SMALL, seed=seed), cfg)


def _mean_action(learner: CPO) -> float:
    return float(
        learner.act(np.zeros((1, 1), np.float32), np.zeros((1, 0)), deterministic=True)[0, 0]
    )


def test_cpo_reaches_the_constrained_optimum_of_the_cmdp(tmp_path: Path) -> None:
    trainer = _bandit_trainer(tmp_path, "cmdp", total_env_steps=10_000)
    trainer.train()
    a_star, _ = QuadraticCostBandit().constrained_optimum(LIMIT)
    learner = trainer.learner
    assert isinstance(learner, CPO)
    assert abs(_mean_action(learner) - a_star) < 0.05
    with (trainer.run_dir / "progress.csv").open() as f:
        costs = [float(r["train/epoch_episode_cost"]) for r in csv.DictReader(f)]
    assert len(costs) == 20
    late = float(np.mean(costs[-5:]))
    assert 0.5 * LIMIT < late < 1.3 * LIMIT  # holds the limit, and binds it (a = 1 costs 1)


def _rollout(learner: CPO, adv_r: torch.Tensor, adv_c: torch.Tensor, cost: float) -> Rollout:
    gen = torch.Generator().manual_seed(0)
    n = adv_r.shape[0]
    x = torch.randn(n, learner.dims.input_dim, generator=gen)
    with torch.no_grad():
        a = learner.sample(x)
        logp = learner.log_prob(x, a)
    return Rollout(x, a, logp, adv_r, adv_c, torch.zeros(n), torch.zeros(n), cost, 1)


def _update_direction(feasible: bool) -> float:
    """Change of the mean action after one update whose reward advantage favours a > μ and whose
    cost advantage penalises it (the same sign)."""
    learner = CPO(
        EnvDims(2, 0, 1), dataclasses.replace(SMALL, cost_limit=1.0, normalize_obs=False), seed=3
    )
    gen = torch.Generator().manual_seed(1)
    n = 2000
    x = torch.randn(n, 2, generator=gen)
    with torch.no_grad():
        mu = learner.policy(x)[0]
        a = learner.sample(x)
        logp = learner.log_prob(x, a)
    push = (a - mu).squeeze(-1)
    batch = Rollout(
        x,
        a,
        logp,
        push / push.std(),
        push - push.mean(),
        torch.zeros(n),
        torch.zeros(n),
        0.0 if feasible else 3.0,  # J_C below / above the limit 1.0
        1,
    )
    before = float(learner.policy(x)[0].detach().mean())
    metrics = learner.update(batch)
    assert metrics["train/line_search_accepted_at"] >= 1
    return float(learner.policy(x)[0].detach().mean()) - before


def test_update_ascends_the_reward_when_feasible_and_descends_the_cost_when_not() -> None:
    assert _update_direction(feasible=True) > 0.0  # the reward surrogate wins
    assert _update_direction(feasible=False) < 0.0  # recovery: the cost surrogate goes down


def test_checkpoint_round_trip(tmp_path: Path) -> None:
    trainer = _bandit_trainer(tmp_path, "rt", total_env_steps=1_000)
    trainer.train()
    learner = trainer.learner
    assert isinstance(learner, CPO)
    assert float(learner.normalizer.count) > 0  # the normaliser has seen the inputs
    learner.save(tmp_path / "cpo")
    loaded = CPO.load(tmp_path / "cpo")
    t1, m1 = learner.state_dict()
    t2, m2 = loaded.state_dict()
    assert sorted(t1) == sorted(t2) and "normalizer.mean" in t1
    for k in t1:
        assert torch.equal(t1[k], t2[k]), k
    assert m1 == m2 and loaded.last_episode_cost == learner.last_episode_cost
    obs = np.random.default_rng(0).normal(size=(5, 1)).astype(np.float32)
    goal = np.zeros((5, 0), np.float32)
    np.testing.assert_array_equal(learner.act(obs, goal, True), loaded.act(obs, goal, True))
    # a tampered statistic is refused
    tensors, meta = learner.state_dict()
    tensors["normalizer.var"] = tensors["normalizer.var"] - 1.0  # its inputs are constant: var 0
    with pytest.raises(ValueError, match="normalizer"):
        CPO(learner.dims, SMALL).load_state_dict(tensors, meta)


class _KilledError(Exception):
    pass


def _rows(path: Path) -> list[dict[str, str]]:
    timing = ("time_s", "perf/sps", "perf/epoch_s", "perf/collect_s")
    with path.open() as f:
        return [{k: v for k, v in r.items() if k not in timing} for r in csv.DictReader(f)]


def test_resumed_run_equals_an_uninterrupted_one(tmp_path: Path) -> None:
    """On the counting envs (episodes of 3–12 steps, truncation, cost on the last step)."""
    config = CPOConfig(hidden_sizes=(8,), cost_limit=0.5, critic_epochs=1, critic_batch_size=16)

    def make(dims: EnvDims, seed: int) -> CPO:
        return CPO(dims, config, seed=seed)

    kw: dict[str, Any] = {**COUNTING_RUN, "learning_starts": 0, "total_env_steps": 600}
    kw.update(epoch_env_steps=100, log_interval=100, checkpoint_interval=200, eval_interval=200)
    full = OnPolicyTrainer(
        counting_vec(2),
        make,
        quiet_trainer_config(tmp_path, run_name="full", **kw),
        eval_env=CountingEnv(),
    )
    full.train()

    def kill(trainer: OnPolicyTrainer) -> None:
        if trainer.env_steps >= 300:  # after the checkpoint at 200, with a row written since
            raise _KilledError

    part = OnPolicyTrainer(
        counting_vec(2),
        make,
        quiet_trainer_config(tmp_path, run_name="part", **kw),
        eval_env=CountingEnv(),
    )
    with pytest.raises(_KilledError):
        part.train(callback=kill)
    resumed = OnPolicyTrainer.resume(part.run_dir, counting_vec(2), make, eval_env=CountingEnv())
    assert resumed.epochs == 2 and 200 <= resumed.env_steps <= 202  # whole vector steps
    resumed.train()
    t_full, _ = full.learner.state_dict()
    t_res, _ = resumed.learner.state_dict()
    for k in t_full:
        assert torch.equal(t_full[k], t_res[k]), k
    assert _rows(full.run_dir / "progress.csv") == _rows(part.run_dir / "progress.csv")
    assert _rows(full.run_dir / "eval.csv") == _rows(part.run_dir / "eval.csv")
    # another algorithm's learner is refused
    with pytest.raises(ValueError, match="config"):
        OnPolicyTrainer.resume(
            part.run_dir,
            counting_vec(2),
            lambda d, s: CPO(d, dataclasses.replace(config, cost_limit=9.0), seed=s),
        )
    # a checkpoint written before a config field existed (no "activation") still resumes with
    # the field at its default; a config that is not a JSON object is refused
    stem = sorted((part.run_dir / "checkpoints").glob("step_*"))[-1] / "learner.json"
    record = json.loads(stem.read_text())
    del record["meta"]["config"]["activation"]
    stem.write_text(json.dumps(record))
    again = OnPolicyTrainer.resume(part.run_dir, counting_vec(2), make)
    assert again.learner.config == config
    record["meta"]["config"] = "tampered"
    stem.write_text(json.dumps(record))
    with pytest.raises(ValueError, match="not a JSON object"):
        OnPolicyTrainer.resume(part.run_dir, counting_vec(2), make)


def test_on_policy_trainer_refuses_off_policy_options(tmp_path: Path) -> None:
    envs = gym.vector.SyncVectorEnv([QuadraticCostBandit])
    for field, value in (
        ("learning_starts", 10),
        ("exploration_noise_beta", 1.0),
        ("collision_cost", 5.0),
    ):
        cfg = quiet_trainer_config(
            tmp_path, max_episode_steps=1, **{"learning_starts": 0, field: value}
        )
        with pytest.raises(ValueError, match=field):
            OnPolicyTrainer(envs, lambda d, s: CPO(d, SMALL, seed=s), cfg)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("target_kl", 0.0),
        ("cg_iters", 0),
        ("line_search_decay", 1.0),
        ("lam", 1.5),
        ("cost_limit", -1.0),
        ("hidden_sizes", ()),
        ("init_log_std", 5.0),
        ("critic_batch_size", True),
        ("activation", "gelu"),
    ],
)
def test_config_names_the_bad_field(field: str, value: Any) -> None:
    with pytest.raises(ValueError, match=field):
        CPOConfig(**{field: value})


class _Sized:
    def __init__(self, steps: int, segments: int) -> None:
        self.steps, self.segments = steps, segments

    def __len__(self) -> int:
        return self.steps


@given(
    cost=st.floats(0.0, 500.0),
    limit=st.floats(0.0, 100.0),
    length=st.floats(1.0, 1000.0),
)
def test_constraint_value_units(cost: float, limit: float, length: float) -> None:
    """'episode': c = J_C − d; 'per_step': the same divided by the mean episode length (the
    units of the per-step cost surrogate's gradient b), as OpenAI's safety-starter-agents."""
    from safe_sac.cpo import constraint_value

    batch = _Sized(1000, 4)
    assert constraint_value(cost, limit, "episode", length, batch) == cost - limit  # type: ignore[arg-type]
    per_step = constraint_value(cost, limit, "per_step", length, batch)  # type: ignore[arg-type]
    assert per_step == pytest.approx((cost - limit) / length)
    # no episode ended yet: J_C counts as 0 and the rollout's steps per segment stand in for L
    assert constraint_value(None, limit, "per_step", None, batch) == pytest.approx(-limit / 250)  # type: ignore[arg-type]


def test_constraint_units_are_validated_and_omnisafes_by_default() -> None:
    assert CPOConfig().constraint_units == "episode"
    with pytest.raises(ValueError, match="constraint_units"):
        CPOConfig(constraint_units="steps")  # type: ignore[arg-type]


def test_tanh_activation_reaches_every_network() -> None:
    """With ``activation='tanh'`` the policy mean and both critics are tanh MLPs: their outputs
    equal a hand-written tanh forward pass of their own weights (and differ from ReLU's)."""
    learner = CPO(EnvDims(3, 0, 2), CPOConfig(hidden_sizes=(8, 8), activation="tanh"), seed=1)
    x = torch.randn(16, 3, generator=torch.Generator().manual_seed(0))
    for net in (learner.policy.mean, learner.reward_critic, learner.cost_critic):
        h, relu_h = x, x
        pairs = list(zip(net.weights, net.biases, strict=True))
        for i, (w, b) in enumerate(pairs):
            h, relu_h = h @ w + b, relu_h @ w + b
            if i < len(pairs) - 1:
                h, relu_h = torch.tanh(h), torch.relu(relu_h)
        out = net(x)
        torch.testing.assert_close(out, h)
        assert not torch.allclose(out, relu_h)
