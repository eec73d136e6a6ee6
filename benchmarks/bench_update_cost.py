"""What one update costs: SPEIS against SAC-Lag at the embedded default's sizes, with SPEIS's
cheaper-update options, and where a SPEIS update's time goes.

    uv run python benchmarks/bench_update_cost.py [--rounds 7] [--updates 40]

Builds the learners of ``uv run apps/train.py`` (SPEIS on SweepGoal) and of ``apps/train.py
sac-lag`` on the same env, fills one replay buffer with 2000 random-policy steps, and times
updates on batches from it, one round of every variant after another (so a slow phase of the
machine hits all of them), 1 torch thread. Variants: SAC-Lag; SPEIS as shipped; SPEIS with
``subgoal_update_interval`` 2 and 4; SPEIS with K (``prior_samples``) halved. Prints the median
ms per update and each variant's median ratio to SAC-Lag over the rounds, then the shipped
SPEIS update's parts (each part timed by wrapping its function; the rest is the critic and
actor steps, the λ, target and metric bookkeeping).
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import tyro

import speis.learner as speis_learner
import speis.losses as speis_losses
from safe_sac import TrainBatch
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig
from safenav_train import ALGOS, DEFAULT_ENV, train_defaults
from safenav_train.envs import make_vector_env


@dataclass(frozen=True)
class Args:
    rounds: int = 7
    """Counted rounds (after one warm-up round)."""
    updates: int = 40
    """Updates per variant per round."""


def _batches(trainer: OffPolicyTrainer, learner: Any, count: int) -> list[TrainBatch]:
    request = learner.batch_request
    rng = np.random.default_rng(0)
    out = []
    for _ in range(count):
        states = (
            trainer.buffer.sample_states(request.state_samples, rng)
            if request.state_samples
            else None
        )
        sample = trainer.buffer.sample(request.batch_size, rng, n_step=request.n_step)
        out.append(TrainBatch.from_numpy(sample, states))
    return out


def main(args: Args) -> None:
    torch.set_num_threads(1)
    speis_app = train_defaults("speis", DEFAULT_ENV)
    lag_app = train_defaults("sac-lag", DEFAULT_ENV)
    config = speis_app.learner
    variants: dict[str, tuple[str, Any]] = {
        "sac-lag": ("sac-lag", lag_app.learner),
        "speis": ("speis", config),
        "speis, subgoal every 2": (
            "speis",
            dataclasses.replace(config, subgoal_update_interval=2),
        ),
        "speis, subgoal every 4": (
            "speis",
            dataclasses.replace(config, subgoal_update_interval=4),
        ),
        f"speis, subgoal every 4, K {config.prior_samples // 2}": (
            "speis",
            dataclasses.replace(
                config, subgoal_update_interval=4, prior_samples=max(1, config.prior_samples // 2)
            ),
        ),
        f"speis, K {config.prior_samples // 2}": (
            "speis",
            dataclasses.replace(config, prior_samples=max(1, config.prior_samples // 2)),
        ),
    }
    with tempfile.TemporaryDirectory() as tmp:
        cls = ALGOS["speis"].learner
        trainer = OffPolicyTrainer(
            make_vector_env(speis_app.run.env, speis_app.run.num_envs),
            lambda dims, seed: cls(dims, config, seed=seed),
            TrainerConfig(
                total_env_steps=2000,
                learning_starts=2000,
                runs_dir=tmp,
                progress_bar=False,
                tensorboard=False,
            ),
        )
        trainer.train()
    dims = trainer.learner.dims
    learners = {
        name: ALGOS[algo].learner(dims, cfg, seed=0)  # type: ignore[arg-type]
        for name, (algo, cfg) in variants.items()
    }
    batches = {name: _batches(trainer, learner, 8) for name, learner in learners.items()}
    times: dict[str, list[float]] = {name: [] for name in learners}
    for r in range(args.rounds + 1):
        for name, learner in learners.items():
            t0 = time.perf_counter()
            for i in range(args.updates):
                learner.update(batches[name][i % 8])
            if r:
                times[name].append((time.perf_counter() - t0) / args.updates * 1e3)
    print(
        f"torch {torch.__version__}, 1 thread; {DEFAULT_ENV}, {config.hidden_sizes} nets, batch "
        f"{config.batch_size}, K {config.prior_samples}; {args.rounds} rounds x {args.updates} "
        "updates per variant"
    )
    print("| variant | ms / update (median) | × SAC-Lag (median over rounds) |")
    print("|---|---|---|")
    for name, values in times.items():
        ratio = statistics.median(v / b for v, b in zip(values, times["sac-lag"], strict=True))
        print(f"| {name} | {statistics.median(values):.2f} | {ratio:.2f} |")

    # where the shipped SPEIS update's time goes
    learner = learners["speis"]
    parts: dict[str, float] = {"subgoal policy step": 0.0, "subgoal samples": 0.0, "prior": 0.0}

    def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*a: Any, **kw: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                parts[name] += time.perf_counter() - t0

        return wrapper

    sub_update = learner.subgoal_trainer.update
    sample, prior = speis_learner.sample_subgoals, speis_losses.subgoal_prior_log_prob
    learner.subgoal_trainer.update = timed("subgoal policy step", sub_update)  # type: ignore[method-assign]
    speis_learner.sample_subgoals = timed("subgoal samples", sample)
    speis_losses.subgoal_prior_log_prob = timed("prior", prior)
    n = args.updates * args.rounds
    t0 = time.perf_counter()
    for i in range(n):
        learner.update(batches["speis"][i % 8])
    total = time.perf_counter() - t0
    speis_learner.sample_subgoals, speis_losses.subgoal_prior_log_prob = sample, prior
    print(f"\nshipped SPEIS update, {n} updates: {total / n * 1e3:.2f} ms each")
    for name, seconds in parts.items():
        print(f"- {name}: {seconds / total:.0%}")
    print(f"- the rest: {1 - sum(parts.values()) / total:.0%}")


if __name__ == "__main__":
    main(tyro.cli(Args))
