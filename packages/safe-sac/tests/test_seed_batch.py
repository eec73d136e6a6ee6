"""Seed-batched SAC / SAC-Lag: each seed of a :class:`SeedBatch` is its own single learner."""

from __future__ import annotations

import dataclasses
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_testenvs import CountingEnv, counting_config, counting_vec

from safe_sac import SAC, EnvDims, GoalFrameSpec, SACConfig, SACLag, SACLagConfig, TrainBatch
from safe_sac.sac_ncmp import SACNCMP, SACNCMPConfig
from safe_sac.seed_batch import SeedBatch
from safe_sac.seed_trainer import SeedBatchTrainer, SeedsInterrupted, check_seeds
from safe_sac.testing import check_seed_isolation
from safe_sac.trainer import OffPolicyTrainer

DIMS = EnvDims(5, 5, 2)
SAC_CFG = SACConfig(hidden_sizes=(16, 16), batch_size=32, learn_alpha=True, n_step=2)
LAG_CFG = SACLagConfig(
    hidden_sizes=(16, 16),
    batch_size=32,
    lambda_interval_steps=10,
    lambda_lr=0.05,
    actor_max_grad_norm=0.5,
    critic_max_grad_norm=1.0,
    goal_frame=GoalFrameSpec(xy=(0, 1), heading=(2,)),
)
NCMP_CFG = SACNCMPConfig(
    hidden_sizes=(16, 16), batch_size=32, learn_alpha=True, critic_max_grad_norm=1.0, n_step=2
)
NCMP_CLAMPED = SACNCMPConfig(
    hidden_sizes=(16, 16),
    batch_size=32,
    risk_target="clamped",
    condition_on_bound=False,
    risk_aggregation="max",
    goal_frame=GoalFrameSpec(xy=(0, 1), heading=(2,)),
)
CASES = [
    (SAC, SAC_CFG),
    (SACLag, LAG_CFG),
    (SACNCMP, NCMP_CFG),  # the chance target, Δ in the actor's input, learned α
    (SACNCMP, NCMP_CLAMPED),
]


def _batch(rng: np.random.Generator, cfg: SACConfig, scale: float = 1.0) -> TrainBatch:
    def f(*shape: int) -> torch.Tensor:
        return torch.as_tensor(rng.standard_normal(shape).astype(np.float32))

    B = cfg.batch_size
    return TrainBatch(
        obs=f(B, 5) * scale,
        action=torch.tanh(f(B, 2)),
        reward=f(B),
        cost=(f(B) > 1.0).float(),
        next_obs=f(B, 5) * scale,
        goal=f(B, 5),
        terminated=(f(B) > 1.5).float(),
        truncated=torch.zeros(B),
        discount=None if cfg.n_step == 1 else torch.full((B,), cfg.gamma**2),
    )


def _state(learner: SAC) -> dict[str, torch.Tensor]:
    tensors, _ = learner.state_dict()
    return tensors


def _close(a: SAC, b: SAC, atol: float) -> None:
    ta, tb = _state(a), _state(b)
    assert ta.keys() == tb.keys()
    for key in ta:
        if ta[key].dtype.is_floating_point:
            # float rounding scales with the tensor (the counting env's Adam moments reach
            # 1e15): the tolerance is relative to the tensor's largest entry, exact for atol 0
            scale = float(tb[key].abs().max()) if atol > 0 and tb[key].numel() else 0.0
            torch.testing.assert_close(
                ta[key], tb[key], atol=atol + 1e-4 * scale, rtol=1e-4 if atol > 0 else 0.0, msg=key
            )
        else:
            assert torch.equal(ta[key], tb[key]), key


@pytest.mark.parametrize(("cls", "cfg"), CASES)
def test_each_seed_equals_a_single_learner_fed_the_same_batches(cls: Any, cfg: Any) -> None:
    seeds = (0, 1, 2)
    singles = [cls(DIMS, cfg, seed=s) for s in seeds]
    batched = [cls(DIMS, cfg, seed=s) for s in seeds]
    group = cls.seed_batch(batched)
    rng = np.random.default_rng(0)
    for u in range(50):
        batches: list[TrainBatch | None] = [_batch(rng, cfg) for _ in seeds]
        if u % 7 == 3:
            batches[1] = None  # seed 1 owes no update this round
        for s, (single, batch) in enumerate(zip(singles, batches, strict=True)):
            single.on_env_steps(10 * u)
            batched[s].on_env_steps(10 * u)
            if batch is not None:
                want = single.update(batch)
                got = group.update([b if i == s else None for i, b in enumerate(batches)])[s]
                assert got is not None and got.keys() == want.keys()
                for key in want:
                    assert got[key] == pytest.approx(want[key], rel=1e-4, abs=1e-5), key
    group.sync_learners()
    for single, seed_learner in zip(singles, batched, strict=True):
        assert single.updates == seed_learner.updates
        _close(single, seed_learner, atol=1e-5)


@pytest.mark.parametrize(("cls", "cfg"), CASES)
def test_one_batched_update_of_all_seeds_equals_single_updates(cls: Any, cfg: Any) -> None:
    seeds = (3, 4, 5, 6)
    singles = [cls(DIMS, cfg, seed=s) for s in seeds]
    batched = [cls(DIMS, cfg, seed=s) for s in seeds]
    group = cls.seed_batch(batched)
    rng = np.random.default_rng(1)
    for u in range(50):
        batches = [_batch(rng, cfg) for _ in seeds]
        active = [not (u % 5 == 2 and s == 0) for s in range(len(seeds))]
        for single, seed_learner, batch, on in zip(singles, batched, batches, active, strict=True):
            single.on_env_steps(10 * u)
            seed_learner.on_env_steps(10 * u)
            if on:
                single.update(batch)
        group.update([b if on else None for b, on in zip(batches, active, strict=True)])
    group.sync_learners()
    for single, seed_learner in zip(singles, batched, strict=True):
        _close(single, seed_learner, atol=1e-5)


@pytest.mark.parametrize(("cls", "cfg"), CASES[1:3], ids=["sac-lag", "sac-ncmp"])
def test_zeroing_one_seeds_batch_leaves_the_others_unchanged(cls: Any, cfg: Any) -> None:
    rng = np.random.default_rng(2)
    check_seed_isolation(
        lambda s: cls(DIMS, cfg, seed=s), lambda u, s: _batch(rng, cfg), updates=20
    )


def test_a_seed_that_sits_out_is_left_exactly_as_it_was() -> None:
    learners = [SAC(DIMS, SAC_CFG, seed=s) for s in (0, 1)]
    group = SeedBatch(learners)
    rng = np.random.default_rng(3)
    group.update([_batch(rng, SAC_CFG), _batch(rng, SAC_CFG)])
    group.sync_learners()
    before = _state(learners[1])
    for _ in range(5):
        group.update([_batch(rng, SAC_CFG), None])
    group.sync_learners()
    after = _state(learners[1])
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert learners[1].updates == 1 and learners[0].updates == 6


def test_seed_batch_refuses_mixed_learners() -> None:
    with pytest.raises(ValueError, match="one algorithm and one config"):
        SeedBatch(
            [SAC(DIMS, SAC_CFG, seed=0), SAC(DIMS, dataclasses.replace(SAC_CFG, tau=0.1), seed=1)]
        )
    with pytest.raises(ValueError, match="at least one"):
        SeedBatch([])


@given(st.lists(st.integers(min_value=-5, max_value=20), max_size=6))
def test_check_seeds_accepts_exactly_distinct_non_negative_seeds(seeds: list[int]) -> None:
    ok = bool(seeds) and min(seeds) >= 0 and len(set(seeds)) == len(seeds)
    if ok:
        assert check_seeds(seeds, "--seeds") == tuple(seeds)
    else:
        with pytest.raises(ValueError, match="--seeds"):
            check_seeds(seeds, "--seeds")


def test_check_seeds_messages_name_the_value() -> None:
    with pytest.raises(ValueError, match=r"--seeds.*got -1"):
        check_seeds([0, -1], "--seeds")
    with pytest.raises(ValueError, match=r"--seeds.*distinct.*got 2 more than once"):
        check_seeds([2, 1, 2], "--seeds")
    with pytest.raises(ValueError, match=r"--seeds needs at least one seed"):
        check_seeds([], "--seeds")


# ---------------------------------------------------------------------- the trainer
TINY_LAG = SACLagConfig(hidden_sizes=(16,), batch_size=16, lambda_interval_steps=20, lambda_lr=0.05)
RUN: dict[str, Any] = dict(
    learning_starts=60,
    checkpoint_interval=150,
    eval_interval=100,
    epoch_env_steps=60,
    buffer_capacity=5_000,
    env_name="counting",
)


def _lag(dims: EnvDims, seed: int) -> SACLag:
    return SACLag(dims, TINY_LAG, seed=seed)


def _trainer(tmp: Path, name: str, seed: int, **kw: Any) -> OffPolicyTrainer:
    cfg = counting_config(tmp, run_name=name, seed=seed, **{**RUN, **kw})
    return OffPolicyTrainer(counting_vec(2), _lag, cfg, eval_env=CountingEnv())


def test_each_seed_of_a_batched_run_is_its_single_run(tmp_path: Path) -> None:
    seeds = (3, 4)
    singles = [_trainer(tmp_path, f"single{s}", s, total_env_steps=120) for s in seeds]
    for t in singles:
        t.train()
    group = SeedBatchTrainer(
        [_trainer(tmp_path, f"batched{s}", s, total_env_steps=120) for s in seeds]
    )
    results = group.train()
    for single, seed_trainer, result in zip(singles, group.trainers, results, strict=True):
        assert result.updates == single.updates == seed_trainer.updates > 40
        assert seed_trainer.env_steps == single.env_steps
        _close(single.learner, seed_trainer.learner, atol=1e-4)  # type: ignore[arg-type]
        # an ordinary run folder: its checkpoint loads as a single learner
        last = sorted((seed_trainer.run_dir / "checkpoints").glob("step_*"))[-1]
        _close(SACLag.load(last / "learner"), seed_trainer.learner, atol=0.0)  # type: ignore[arg-type]


class KilledError(Exception):
    pass


def test_a_killed_batched_run_resumes_exactly(tmp_path: Path) -> None:
    seeds = (5, 6)
    full = SeedBatchTrainer([_trainer(tmp_path, f"full{s}", s, total_env_steps=450) for s in seeds])
    full.train()
    part = SeedBatchTrainer([_trainer(tmp_path, f"part{s}", s, total_env_steps=450) for s in seeds])

    def kill(trainer: OffPolicyTrainer) -> None:
        if trainer.env_steps >= 330:
            raise KilledError

    original = part.trainers[0].finish_step

    def finish_then_maybe_die(loop: Any, before: int, produced: int) -> None:
        original(loop, before, produced)
        kill(part.trainers[0])

    part.trainers[0].finish_step = finish_then_maybe_die  # type: ignore[method-assign]
    with pytest.raises(KilledError):
        part.train()
    resumed = SeedBatchTrainer.resume(
        [t.run_dir for t in part.trainers],
        lambda d: OffPolicyTrainer.resume(d, counting_vec(2), _lag, eval_env=CountingEnv()),
    )
    assert all(300 <= t.env_steps < 303 for t in resumed.trainers)
    resumed.train()
    for a, b in zip(full.trainers, resumed.trainers, strict=True):
        ta, tb = _state(a.learner), _state(b.learner)  # type: ignore[arg-type]
        assert all(torch.equal(ta[k], tb[k]) for k in ta)
        assert (a.run_dir / "eval.csv").read_text().count("\n") == (
            b.run_dir / "eval.csv"
        ).read_text().count("\n")
    # one seed's folder also resumes alone, as an ordinary run
    alone = OffPolicyTrainer.resume(
        part.trainers[1].run_dir, counting_vec(2), _lag, eval_env=CountingEnv(), total_env_steps=480
    )
    alone.train()
    assert alone.env_steps >= 480


def test_ctrl_c_checkpoints_every_seed_where_it_stopped(tmp_path: Path) -> None:
    seeds = (1, 2)
    part = SeedBatchTrainer([_trainer(tmp_path, f"part{s}", s, total_env_steps=360) for s in seeds])
    original = part.trainers[1].finish_step

    def finish_then_interrupt(loop: Any, before: int, produced: int) -> None:
        original(loop, before, produced)
        if before < 200 <= part.trainers[1].env_steps:
            signal.raise_signal(signal.SIGINT)

    part.trainers[1].finish_step = finish_then_interrupt  # type: ignore[method-assign]
    handler = signal.getsignal(signal.SIGINT)
    with pytest.raises(SeedsInterrupted) as stop:
        part.train()
    assert signal.getsignal(signal.SIGINT) is handler  # put back
    assert [s.run_dir for s in stop.value.stops] == [t.run_dir for t in part.trainers]
    for s, t in zip(stop.value.stops, part.trainers, strict=True):
        assert s.checkpoint.name == f"step_{t.env_steps:010d}"
        assert 200 <= t.env_steps < 204
    resumed = SeedBatchTrainer.resume(
        [t.run_dir for t in part.trainers],
        lambda d: OffPolicyTrainer.resume(d, counting_vec(2), _lag, eval_env=CountingEnv()),
    )
    part.batch.sync_learners()
    for a, b in zip(part.trainers, resumed.trainers, strict=True):
        assert (a.env_steps, a.updates) == (b.env_steps, b.updates)
        ta, tb = _state(a.learner), _state(b.learner)  # type: ignore[arg-type]
        assert all(torch.equal(ta[k], tb[k]) for k in ta)  # the checkpoint is the state it had
    assert all(r.env_steps >= 360 for r in resumed.train())
