"""Time a SAC-NCMP training step (with the N-sample check) against a SAC-Lag training step.

A training step is one vector step of the shared trainer after its warm-up: the policy's
actions, the env step (for SAC-NCMP with the check of ``safenav_envs.polamp.risk``: n_envs × N
look-aheads in one batched step and sense), storing, and the updates that step triggers (the
preset's 0.5 updates per env step: 2 per vector step of 4 envs). Both learners take the CLI's
defaults on POLAMP level 1 (``train_defaults``), so the networks, batch and update ratio are the
same; the runs alternate (SAC-Lag, SAC-NCMP, SAC-Lag, ...) so a slow phase of the machine hits
both. Prints the median seconds per training step and the ratio, and the check alone.

    OMP_NUM_THREADS=1 uv run python benchmarks/bench_sac_ncmp.py [--samples 32] [--steps 1500]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import statistics
import tempfile
import time
from typing import Any

import numpy as np
import torch

from safe_sac.trainer import OffPolicyTrainer, TrainerConfig
from safenav_envs.polamp.risk import violation_fraction
from safenav_train import ALGOS, train_defaults
from safenav_train.envs import make_train_envs

ENV = "SafeNav/PolampLevel1-v0"


def step_seconds(algo: str, samples: int, steps: int, warmup: int, runs_dir: str) -> list[float]:
    """Seconds of each vector step after the warm-up of one training of ``algo``."""
    app = train_defaults(algo, ENV)
    config: Any = app.learner
    if algo == "sac-ncmp":
        config = dataclasses.replace(config, check_samples=samples)
    cls = ALGOS[algo].learner
    envs = make_train_envs(ENV, app.run.num_envs, None, config)
    trainer_config = TrainerConfig(
        total_env_steps=warmup + steps,
        learning_starts=warmup,
        updates_per_step=app.trainer.updates_per_step,
        runs_dir=runs_dir,
        progress_bar=False,
        tensorboard=False,
        checkpoint_interval=0,
        eval_interval=0,
    )
    trainer = OffPolicyTrainer(envs, lambda d, s: cls(d, config, seed=s), trainer_config)
    stamps: list[tuple[int, float]] = []
    trainer.train(callback=lambda t: stamps.append((t.env_steps, time.perf_counter())))
    envs.close()
    return [
        b - a
        for (_, a), (n, b) in itertools.pairwise(stamps)
        if n > warmup + app.run.num_envs  # the updates have started
    ]


def check_seconds(n_envs: int, samples: int, reps: int = 200) -> float:
    """Median seconds of one check of ``n_envs`` cars × ``samples`` noisy actions."""
    envs = make_train_envs(ENV, 1, None, None)
    sim = envs.unwrapped.sim  # type: ignore[attr-defined]
    rng = np.random.default_rng(0)
    states = np.tile(envs.unwrapped.states, (n_envs, 1))  # type: ignore[attr-defined]
    envs.reset(seed=0)
    out = []
    for _ in range(reps):
        noise = rng.standard_normal((n_envs, samples, 2))
        t0 = time.perf_counter()
        violation_fraction(sim, states, rng.uniform(-1, 1, (n_envs, 2)), noise)
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=32, help="N of the check")
    parser.add_argument("--steps", type=int, default=1500, help="timed env steps per run")
    parser.add_argument("--warmup", type=int, default=1000, help="env steps before updates")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    times: dict[str, list[float]] = {"sac-lag": [], "sac-ncmp": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for algo in times:
                times[algo] += step_seconds(algo, args.samples, args.steps, args.warmup, tmp)
    lag, ncmp = (statistics.median(times[a]) * 1e3 for a in ("sac-lag", "sac-ncmp"))
    n_envs = train_defaults("sac-ncmp", ENV).run.num_envs
    check = check_seconds(n_envs, args.samples) * 1e3
    print(f"{ENV}, {n_envs} envs, N = {args.samples}, {args.rounds} rounds of {args.steps} steps")
    print("| training step | median ms | steps timed |")
    print("|---|---|---|")
    print(f"| SAC-Lag | {lag:.2f} | {len(times['sac-lag'])} |")
    print(f"| SAC-NCMP (check N = {args.samples}) | {ncmp:.2f} | {len(times['sac-ncmp'])} |")
    print(f"ratio SAC-NCMP / SAC-Lag: {ncmp / lag:.2f}x (target <= 1.5x)")
    print(f"the check alone ({n_envs} x {args.samples} look-aheads): {check:.3f} ms")


if __name__ == "__main__":
    main()
