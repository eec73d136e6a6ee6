"""S seeds of one SAC / SAC-Lag / SPEIS run trained in one process, their updates batched.

:class:`SeedBatchTrainer` drives S ordinary :class:`~safe_sac.trainer.OffPolicyTrainer` s, one
per seed, step by step: each collects from its own envs into its own replay buffer with its own
RNG streams, logs, evaluates and checkpoints into its own, ordinary run folder, exactly as it
would alone (:meth:`OffPolicyTrainer.collect_phase` and :meth:`OffPolicyTrainer.finish_step`
are the two halves of its own loop). Only the updates are shared: each seed keeps its own
update-to-data schedule, and every round of updates is one :meth:`SeedBatch.update` in which
the seeds that owe no update sit out (unchanged, their sample and noise streams not drawn).

So each seed's run is its single-seed run, up to float rounding of the batched arithmetic, and
each folder can be evaluated, tabulated or resumed alone (``train.py resume``) or with the
others (:meth:`SeedBatchTrainer.resume`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from safe_sac.seed_batch import SeedBatch
from safe_sac.trainer import OffPolicyTrainer, TrainLoop
from safe_sac.trainer_config import TrainingInterrupted, TrainResult, _StopOnInterrupt

__all__ = ["SeedBatchTrainer", "SeedsInterrupted", "check_seeds"]


def check_seeds(seeds: Sequence[int], field: str = "seeds") -> tuple[int, ...]:
    """The seeds as a tuple; ``ValueError`` naming ``field`` for none, a non-integer, a negative
    one or a repeated one."""
    out = tuple(seeds)
    if not out:
        raise ValueError(f"{field} needs at least one seed, got none")
    for seed in out:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ValueError(f"{field}: every seed must be an integer in [0, 2**63), got {seed!r}")
    repeated = sorted({s for s in out if out.count(s) > 1})
    if repeated:
        raise ValueError(f"{field}: seeds must be distinct, got {repeated[0]} more than once")
    return out


class SeedsInterrupted(TrainingInterrupted):
    """The first Ctrl-C of a seed-batched run: every seed wrote a checkpoint at its step."""

    def __init__(self, stops: Sequence[TrainingInterrupted]) -> None:
        first = stops[0]
        super().__init__(first.run_dir, first.env_steps, first.total_env_steps, first.checkpoint)
        self.stops = list(stops)


class SeedBatchTrainer:
    """Trains the learners of several trainers (one per seed) with batched updates.

    The trainers' seeds must be distinct and their learners of one class and one config, a class
    with a ``seed_batch`` hook (SAC and SAC-Lag: :class:`~safe_sac.seed_batch.SeedBatch`; SPEIS:
    ``speis.seed_batch.SPEISSeedBatch``). Their other settings may differ: each keeps its
    own update schedule, budget, evaluations and checkpoints, and one whose budget is spent sits
    out until the others are done."""

    def __init__(self, trainers: Sequence[OffPolicyTrainer]) -> None:
        self.trainers = list(trainers)
        if not self.trainers:
            raise ValueError("SeedBatchTrainer needs at least one trainer, got none")
        check_seeds([t.config.seed for t in self.trainers], "trainer seeds")
        learners = [t.learner for t in self.trainers]
        kinds = {type(learner) for learner in learners}
        if len(kinds) > 1:
            names = sorted(k.__name__ for k in kinds)
            raise ValueError(f"seed-batched learners must share one algorithm, got {names}")
        make_batch = getattr(type(learners[0]), "seed_batch", None)
        if make_batch is None:
            raise ValueError(
                "seed batching supports learners with a seed_batch hook (SAC, SAC-Lag, SAC-NCMP, SPEIS, "
                f"SPEIS-noSAFETY), got {type(learners[0]).__name__}"
            )
        self.batch: SeedBatch = make_batch(learners)
        for t in self.trainers:
            t.before_checkpoint.append(self.batch.sync_learners)

    @classmethod
    def resume(
        cls,
        run_dirs: Sequence[str | Path],
        make_trainer: Callable[[Path], OffPolicyTrainer],
    ) -> SeedBatchTrainer:
        """Continue the seeds' runs from their latest checkpoints together:
        ``make_trainer(run_dir)`` resumes one (e.g. :meth:`OffPolicyTrainer.resume` with its
        envs); the seed batch is built from the learners as loaded."""
        return cls([make_trainer(Path(d)) for d in run_dirs])

    @property
    def seeds(self) -> list[int]:
        return [t.config.seed for t in self.trainers]

    def _run_updates(self, active: Sequence[bool]) -> None:
        """Every seed's due updates (its own schedule), round by round, one batched update per
        round; a seed with none left in a round sits it out."""
        due = [t._due_updates() if on else 0 for t, on in zip(self.trainers, active, strict=True)]
        for r in range(max(due, default=0)):
            batches = [
                t._sample_batch() if d > r else None
                for t, d in zip(self.trainers, due, strict=True)
            ]
            for t, metrics in zip(self.trainers, self.batch.update(batches), strict=True):
                if metrics is not None:
                    t.updates += 1
                    t.progress.add_metrics(metrics)

    def train(self) -> list[TrainResult]:
        """Run every seed until its ``total_env_steps``; one :class:`TrainResult` per seed."""
        from tqdm.auto import tqdm  # type: ignore[import-untyped]

        trainers = self.trainers
        loops: list[TrainLoop] = []
        stop = _StopOnInterrupt()
        bar = tqdm(
            total=sum(t.config.total_env_steps for t in trainers),
            initial=sum(t.env_steps for t in trainers),
            disable=not trainers[0].config.progress_bar,
            unit="step",
            desc=f"{len(trainers)} seeds",
        )
        try:
            for t in trainers:
                loops.append(t.start_loop(progress_bar=False))
            stop.__enter__()
            while True:
                active = [not t.finished for t in trainers]
                if not any(active):
                    break
                if stop.requested:
                    raise SeedsInterrupted(
                        [
                            t._stop_with_checkpoint()
                            for t, on in zip(trainers, active, strict=True)
                            if on
                        ]
                    )
                steps = [
                    t.collect_phase(loop) if on else (0, 0)
                    for t, loop, on in zip(trainers, loops, active, strict=True)
                ]
                self._run_updates(active)
                for t, loop, on, (before, produced) in zip(
                    trainers, loops, active, steps, strict=True
                ):
                    if on:
                        t.finish_step(loop, before, produced)
                        bar.update(produced)
        finally:
            stop.__exit__()
            bar.close()
            for t, loop in zip(trainers, loops, strict=False):
                t.end_loop(loop)
        return [
            TrainResult(t.run_dir, t.env_steps, t.updates, loop.final_eval)
            for t, loop in zip(trainers, loops, strict=True)
        ]
