"""CPO's on-policy path on a SafeNav Goal task: collection throughput through the batched vector
env with the policy's forward pass, and the wall time of one CPO epoch (collection, GAE, the
CPO step, the critic regression), split into its parts.

    OMP_NUM_THREADS=1 uv run python benchmarks/bench_cpo.py [--env SafeNav/PointGoal-v0]
        [--num-envs 32] [--epoch-steps 20000] [--epochs 3]

Prints one line per measurement (env steps/s of collection alone, of collection with the policy,
and per epoch the seconds of collection, rollout finish and update).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from typing import Any

import numpy as np
import torch

import safenav_envs
from safe_sac.collector import Collector
from safe_sac.cpo import CPO
from safe_sac.cpo_config import CPOConfig
from safe_sac.onpolicy_trainer import OnPolicyTrainer
from safe_sac.trainer_config import TrainerConfig


def cpo_arguments(doc: str | None) -> argparse.ArgumentParser:
    """The options the CPO scripts share: the env, its vector size and the epoch size."""
    parser = argparse.ArgumentParser(description=(doc or "").splitlines()[0])
    parser.add_argument("--env", default="SafeNav/PointGoal-v0")
    parser.add_argument("--num-envs", type=int, default=32)
    parser.add_argument("--epoch-steps", type=int, default=20_000)
    return parser


def dense_vector_env(args: argparse.Namespace) -> Any:
    """The native vector env of ``args.env`` with the dense reward, one MuJoCo thread."""
    return safenav_envs.make_vector_env(args.env, args.num_envs, reward="dense", nthread=1)


def main() -> None:
    parser = cpo_arguments(__doc__)
    parser.add_argument("--epochs", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    envs = dense_vector_env(args)
    config = TrainerConfig(
        total_env_steps=args.epoch_steps * args.epochs,
        learning_starts=0,
        epoch_env_steps=args.epoch_steps,
        eval_interval=0,
        checkpoint_interval=0,
        tensorboard=False,
        progress_bar=False,
        runs_dir=tempfile.mkdtemp(prefix="bench_cpo_"),
    )
    trainer = OnPolicyTrainer(envs, lambda dims, seed: CPO(dims, CPOConfig(), seed=seed), config)
    learner = trainer.learner

    # collection alone: random actions through the same collector (no policy forward)
    rng = np.random.default_rng(0)
    probe = Collector(envs, max_episode_steps=trainer.max_episode_steps, action_rng=rng)
    probe.reset_all(0)
    a_dim = trainer.dims.action_dim

    def random_policy(state: np.ndarray, goal: np.ndarray, noise: object) -> np.ndarray:
        return rng.uniform(-1, 1, (len(state), a_dim)).astype(np.float32)

    def sink(*_: object) -> None:
        return None

    for label, policy in (
        ("random actions", random_policy),
        ("CPO policy", learner.rollout_policy),
    ):
        t0, steps = time.perf_counter(), 0
        while steps < args.epoch_steps:
            steps += probe.step(policy, sink)[0]
        rate = steps / (time.perf_counter() - t0)
        print(f"collection, {label}: {rate:,.0f} env steps/s ({args.num_envs} envs)")

    for epoch in range(args.epochs):
        t0 = time.perf_counter()
        trainer.collector.reset_all(epoch)
        collected = 0
        while collected < args.epoch_steps:
            produced, _ = trainer.collector.step(learner.rollout_policy, trainer.store.add)
            collected += produced
        trainer.collector.cut_running(trainer.store.add)
        t1 = time.perf_counter()
        rollout = learner.finish_rollout(trainer.store, 10.0)
        t2 = time.perf_counter()
        metrics = learner.update(rollout)
        t3 = time.perf_counter()
        print(
            f"epoch {epoch}: {collected} steps, collect {t1 - t0:.2f} s "
            f"({collected / (t1 - t0):,.0f}/s), finish {t2 - t1:.2f} s, update {t3 - t2:.2f} s, "
            f"total {t3 - t0:.2f} s, case {int(metrics['train/cpo_case'])}"
        )


if __name__ == "__main__":
    main()
