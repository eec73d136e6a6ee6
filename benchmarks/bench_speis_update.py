"""Time one SPEIS update of the embedded default, with and without the critic-only path.

SPEIS computes its critics with safe-sac's ``compute_losses``. The cost critics at fresh actor
samples (``q_cost``) are read only by the per-step λ rule, about once per 1000 env steps, so
updates without a λ step take the critic-only path (``compute_losses(..., actor=False)``: no
actor sample on s, no Q(s, π(s))). This script builds the embedded default's learner and replay
buffer exactly as ``uv run apps/train.py`` does (SweepGoal, 4 envs, 5000 warm-up steps), then
times updates on batches from that buffer, alternating rounds of the critic-only path (the code
as shipped) and of the old path (forcing ``policy_cost=True`` on every update), and checks
that both leave the parameters bit-identical. Medians and per-round ratios are printed.

    uv run python benchmarks/bench_speis_update.py [--rounds 8] [--updates 60]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from typing import Any

import _bench
import numpy as np
import torch

import speis.learner as speis_learner
from safe_sac import TrainBatch
from safenav_train import ALGOS, DEFAULT_ENV, train_defaults


def _params(learner: Any) -> list[torch.Tensor]:
    mods = [learner.nets.actor, learner.nets.critic, learner.target_actor, learner.subgoal_policy]
    return [p.detach() for m in mods for p in m.parameters()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--updates", type=int, default=60, help="updates per round")
    args = parser.parse_args()
    torch.set_num_threads(1)
    app = train_defaults("speis", DEFAULT_ENV)  # what `uv run apps/train.py` trains
    cls, config = ALGOS["speis"].learner, app.learner
    trainer = _bench.warm_trainer(app, lambda dims, seed: cls(dims, config, seed=seed))
    request = trainer.learner.batch_request
    rng = np.random.default_rng(0)
    batches = [
        TrainBatch.from_numpy(
            trainer.buffer.sample(request.batch_size, rng, n_step=request.n_step),
            trainer.buffer.sample_states(request.state_samples, rng),
        )
        for _ in range(16)
    ]
    print(
        f"torch {torch.__version__}, 1 thread; {app.run.env}, {config.hidden_sizes} nets, batch "
        f"{config.batch_size}, K {config.prior_samples}; {args.rounds} rounds x {args.updates} "
        "updates"
    )
    shipped = speis_learner.compute_critic_losses

    def old_path(*a: Any, **kw: Any) -> Any:
        return shipped(*a, **{**kw, "policy_cost": True})

    twins = {"critic-only": trainer.learner, "old": copy.deepcopy(trainer.learner)}
    times: dict[str, list[float]] = {name: [] for name in twins}
    for r in range(args.rounds + 1):  # round 0 warms up
        for name, learner in twins.items():
            speis_learner.compute_critic_losses = shipped if name == "critic-only" else old_path
            t0 = time.perf_counter()
            for i in range(args.updates):
                learner.update(batches[i % len(batches)])
            if r:
                times[name].append((time.perf_counter() - t0) / args.updates * 1e3)
    speis_learner.compute_critic_losses = shipped
    same = all(
        torch.equal(a, b)
        for a, b in zip(_params(twins["critic-only"]), _params(twins["old"]), strict=True)
    )
    ratios = [o / c for o, c in zip(times["old"], times["critic-only"], strict=True)]
    print(
        f"old path {statistics.median(times['old']):.2f} ms/update, critic-only path "
        f"{statistics.median(times['critic-only']):.2f} ms/update: median ratio "
        f"{statistics.median(ratios):.3f}x (per round {', '.join(f'{x:.2f}' for x in ratios)})"
    )
    print(f"parameters after {(args.rounds + 1) * args.updates} updates bit-identical: {same}")


if __name__ == "__main__":
    main()
