"""Seed-batched SAC-Lag or SPEIS (``apps/train.py sac-lag|speis --seeds ...``) against one seed.

Three measurements, all at the ``--algo``'s defaults of the embedded env (sac-lag on SweepGoal:
(64, 64) nets, batch 256, 2 reward + 2 cost critics, 4 envs, 0.5 updates per env step; speis:
the embedded default, ``uv run apps/train.py``), 1 torch thread:

* ``updates``: one update of a single learner against one seed-batch update of S seeds (each
  seed its own batch; :class:`SeedBatch`, for SPEIS ``speis.seed_batch.SPEISSeedBatch``), for
  S = 1, 4, 8, in interleaved rounds on batches from a replay buffer filled by the default
  warm-up; medians and median per-round ratios.
* ``critic`` (sac-lag only): how to batch: the forward and backward of S critic ensembles as S modules, as
  ``torch.func.vmap`` over ``functional_call`` with ``stack_module_state``, and as the stacked
  ``baddbmm`` of :class:`SeedBatch`.
* ``wall``: the training loop (collection, updates, logging, checkpoints; no evaluation) of one
  seed against S seeds in one :class:`SeedBatchTrainer`, with ``--steps`` env steps per seed of
  which ``--learning-starts`` are warm-up, S = 1, 4, 8 in turn, ``--repeats`` times; median
  wall times and median per-repeat ratios.

    uv run python benchmarks/bench_seed_batch.py [--algo sac-lag|speis] [--rounds 7]
        [--updates 30] [--steps 3000] [--learning-starts 1000] [--repeats 3]
        [--only updates|critic|wall]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import _bench
import torch
from torch.func import functional_call, stack_module_state, vmap

from safe_sac import SACLag, TrainBatch
from safe_sac.learner import EnvDims
from safe_sac.seed_batch import SeedBatch
from safe_sac.seed_trainer import SeedBatchTrainer
from safe_sac.trainer import OffPolicyTrainer
from safenav_train import DEFAULT_ENV, train_defaults
from safenav_train.envs import make_vector_env

SIZES = (1, 4, 8)


def _app(algo: str) -> Any:
    return train_defaults(algo, DEFAULT_ENV)


def _learner_class(app: Any) -> Any:
    """SACLag, or SPEIS for a SPEIS config."""
    if type(app.learner).__name__ == "SPEISConfig":
        from speis import SPEIS

        return SPEIS
    return SACLag


def _batches(app: Any, count: int) -> tuple[EnvDims, list[TrainBatch]]:
    """Batches (with the learner's state samples) from a replay buffer after the default
    warm-up (random actions), drawn as the trainer draws them."""
    config, cls = app.learner, _learner_class(app)
    trainer = _bench.warm_trainer(app, lambda dims, seed: cls(dims, config, seed=seed))
    return trainer.dims, [trainer._sample_batch() for _ in range(count)]


def _rounds(
    jobs: dict[str, Callable[[int], None]], rounds: int, steps: int
) -> dict[str, list[float]]:
    """ms per step of each job, per round (round 0 warms up and is dropped)."""
    times: dict[str, list[float]] = {name: [] for name in jobs}
    for r in range(rounds + 1):
        for name, job in jobs.items():
            t0 = time.perf_counter()
            for i in range(steps):
                job(i)
            if r:
                times[name].append((time.perf_counter() - t0) / steps * 1e3)
    return times


def _report(times: dict[str, list[float]], base: str, unit: str) -> None:
    for name, values in times.items():
        ratios = [v / b for v, b in zip(values, times[base], strict=True)]
        print(
            f"  {name:<28} {statistics.median(values):8.2f} {unit}   "
            f"median ratio to {base}: {statistics.median(ratios):.2f}x"
        )


def bench_updates(app: Any, rounds: int, updates: int) -> None:
    config, cls = app.learner, _learner_class(app)
    dims, batches = _batches(app, 16)
    single = cls(dims, config, seed=0)
    groups = {S: cls.seed_batch([cls(dims, config, seed=s) for s in range(S)]) for S in SIZES}
    name = cls.__name__

    def one(i: int) -> None:
        single.update(batches[i % 16])

    def batched(S: int) -> Callable[[int], None]:
        def job(i: int) -> None:
            groups[S].update([batches[(i + s) % 16] for s in range(S)])

        return job

    jobs = {f"single {name}.update": one} | {f"seed batch, S = {S}": batched(S) for S in SIZES}
    print(
        f"per update (ms; one update of every seed), {config.hidden_sizes} nets, batch "
        f"{config.batch_size}, {rounds} rounds x {updates} updates:"
    )
    _report(_rounds(jobs, rounds, updates), f"single {name}.update", "ms")


def _critic_jobs(S: int, dims: EnvDims, config: Any, batches: list[TrainBatch]) -> dict[str, Any]:
    """Forward + backward of S critic ensembles, three ways."""
    learners = [SACLag(dims, config, seed=s) for s in range(S)]
    critics = [lr.nets.critic for lr in learners]
    x = torch.stack([torch.cat((b.obs, b.goal), -1) for b in batches[:S]])
    a = torch.stack([b.action for b in batches[:S]])
    params, buffers = stack_module_state(critics)
    base = critics[0]

    def call(p: dict[str, torch.Tensor], b: dict[str, torch.Tensor], xs: Any, acts: Any) -> Any:
        return functional_call(base, (p, b), (xs, acts))

    def loop(i: int) -> None:
        total = sum(c(x[s], a[s]).square().mean() for s, c in enumerate(critics))
        total.backward()  # type: ignore[attr-defined]

    def vmapped(i: int) -> None:
        vmap(call)(params, buffers, x, a).square().mean().backward()  # type: ignore[no-untyped-call]

    group = SeedBatch(learners)

    def stacked(i: int) -> None:
        proj = group._projection(x, group.critic_w, group.critic_b)
        group._critic(proj, a, group.critic_w, group.critic_b).square().mean().backward()

    return {f"S = {S}: {S} modules": loop, f"S = {S}: vmap": vmapped, f"S = {S}: stacked": stacked}


def bench_critic(app: Any, rounds: int, updates: int) -> None:
    dims, batches = _batches(app, 8)
    print(f"critic ensemble forward + backward (ms), {rounds} rounds x {updates}:")
    for S in (4, 8):
        jobs = _critic_jobs(S, dims, app.learner, batches)
        _report(_rounds(jobs, rounds, updates), f"S = {S}: {S} modules", "ms")


def bench_wall(app: Any, steps: int, learning_starts: int, repeats: int) -> None:
    config, cls = app.learner, _learner_class(app)

    def trainer(tmp: str, seed: int) -> OffPolicyTrainer:
        cfg = dataclasses.replace(
            app.trainer,
            total_env_steps=steps,
            learning_starts=learning_starts,
            seed=seed,
            runs_dir=tmp,
            run_name=f"seed{seed}",
            progress_bar=False,
            tensorboard=False,
            eval_interval=0,
        )
        return OffPolicyTrainer(
            make_vector_env(app.run.env, app.run.num_envs),
            lambda dims, s: cls(dims, config, seed=s),
            cfg,
        )

    print(
        f"training loop wall time (s), {steps} env steps per seed ({learning_starts} warm-up), "
        f"{app.run.num_envs} envs, {app.trainer.updates_per_step} updates per env step, no eval; "
        f"{repeats} repeats of S = {', '.join(map(str, SIZES))} in turn:"
    )
    walls: dict[int, list[float]] = {S: [] for S in SIZES}
    updates: dict[int, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for S in SIZES:
                folder = str(Path(tmp) / f"r{r}S{S}")
                t0 = time.perf_counter()
                if S == 1:
                    one = trainer(folder, 0)
                    one.train()
                    updates[S] = one.updates
                else:
                    group = SeedBatchTrainer([trainer(folder, s) for s in range(S)])
                    updates[S] = sum(res.updates for res in group.train())
                walls[S].append(time.perf_counter() - t0)
    for S in SIZES:
        ratios = [w / b for w, b in zip(walls[S], walls[1], strict=True)]
        label = "single OffPolicyTrainer" if S == 1 else f"SeedBatchTrainer, S = {S}"
        print(
            f"  {label:<28} {statistics.median(walls[S]):8.1f} s   median ratio to one seed: "
            f"{statistics.median(ratios):.2f}x (per repeat {', '.join(f'{x:.2f}' for x in ratios)}; "
            f"{updates[S]} updates in all)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--updates", type=int, default=30, help="updates per round")
    parser.add_argument("--steps", type=int, default=3000, help="env steps per seed (wall)")
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3, help="wall: repeats of S = 1, 4, 8")
    parser.add_argument("--only", choices=("updates", "critic", "wall"), default=None)
    parser.add_argument("--algo", choices=("sac-lag", "speis"), default="sac-lag")
    args = parser.parse_args()
    torch.set_num_threads(1)
    app = _app(args.algo)
    print(f"torch {torch.__version__}, 1 thread; {args.algo} on {app.run.env}")
    if args.only in (None, "updates"):
        bench_updates(app, args.rounds, args.updates)
    if args.only in (None, "critic") and args.algo == "sac-lag":
        bench_critic(app, args.rounds, args.updates)
    if args.only in (None, "wall"):
        bench_wall(app, args.steps, args.learning_starts, args.repeats)


if __name__ == "__main__":
    main()
