"""Seed-batched SPEIS: each seed of a :class:`SPEISSeedBatch` is its own single learner."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
import torch
from speis_strategies import hand_batch, make_learner

from safe_sac import GoalFrameSpec
from safe_sac.learner import TrainBatch
from safe_sac.seed_batch import SeedBatch
from safe_sac.testing import check_seed_isolation
from speis import SPEIS
from speis.seed_batch import SPEISSeedBatch
from subgoals import SubgoalConfig

OBS, ACT = 5, 2
CASES: dict[str, dict[str, Any]] = {
    # the per-step λ rule (its step due every 10 env steps), clipping, m-step discounts,
    # π^H every 2nd update with the Lagrangian value, mean cost heads, the goal frame
    "speis": {
        "actor_max_grad_norm": 0.5,
        "critic_max_grad_norm": 1.0,
        "subgoal_update_interval": 2,
        "subgoal_value": "lagrangian",
        "cost_aggregation": "mean",
        "goal_frame": GoalFrameSpec(xy=(0, 1), heading=(2,)),
        "subgoal": SubgoalConfig(hidden_sizes=(16, 16), max_grad_norm=5.0, loss_reduction="mean"),
    },
    # the presets' per-epoch rule and λ cap
    "speis-per-epoch": {"lambda_rule": "per_epoch", "lambda_max": 1.5, "n_step": 2},
    "speis-nosafety": {"safety": False, "prior_tau": 0.05},
}


def _batch(seed: int, discount: bool) -> TrainBatch:
    b = hand_batch(8, OBS, ACT, seed=seed)
    if discount:
        b = dataclasses.replace(b, discount=torch.full((8,), 0.99**2))
    return b


def _state(learner: SPEIS) -> dict[str, torch.Tensor]:
    return learner.state_dict()[0]


def _close(a: SPEIS, b: SPEIS) -> None:
    ta, tb = _state(a), _state(b)
    assert ta.keys() == tb.keys()
    for key in ta:
        if ta[key].dtype.is_floating_point:
            scale = float(tb[key].abs().max()) if tb[key].numel() else 0.0
            torch.testing.assert_close(
                ta[key], tb[key], atol=1e-5 + 1e-4 * scale, rtol=1e-4, msg=key
            )
        else:
            assert torch.equal(ta[key], tb[key]), key


@pytest.mark.parametrize("case", list(CASES))
def test_each_seed_equals_a_single_learner_fed_the_same_batches(case: str) -> None:
    overrides = CASES[case]
    seeds = (0, 1, 2)
    singles = [make_learner(OBS, ACT, seed=s, **overrides) for s in seeds]
    batched = [make_learner(OBS, ACT, seed=s, **overrides) for s in seeds]
    group = SPEIS.seed_batch(batched)
    assert isinstance(group, SPEISSeedBatch)
    discount = "n_step" in overrides
    for u in range(50):
        batches: list[TrainBatch | None] = [_batch(100 * u + s, discount) for s in seeds]
        if u % 7 == 3:
            batches[1] = None  # seed 1 owes no update this round
        for single, seed_learner in zip(singles, batched, strict=True):
            single.on_env_steps(10 * u)
            seed_learner.on_env_steps(10 * u)
            if u % 10 == 9:  # the per-epoch rule's step (a no-op for per-step)
                single.on_epoch_end(2.0 + u)
                seed_learner.on_epoch_end(2.0 + u)
        wants = [
            None if b is None else sg.update(b) for sg, b in zip(singles, batches, strict=True)
        ]
        gots = group.update(batches)
        for want, got in zip(wants, gots, strict=True):
            assert (want is None) == (got is None)
            if want is not None and got is not None:
                assert got.keys() == want.keys()
                for key in want:
                    assert got[key] == pytest.approx(want[key], rel=1e-3, abs=1e-4), key
    group.sync_learners()
    for single, seed_learner in zip(singles, batched, strict=True):
        assert single.updates == seed_learner.updates
        assert single.subgoal_trainer.num_updates == seed_learner.subgoal_trainer.num_updates
        if single.constraint is not None:
            assert seed_learner.constraint is not None
            assert float(single.constraint.value) == pytest.approx(
                float(seed_learner.constraint.value), rel=1e-4
            )
        _close(single, seed_learner)


def test_a_saved_seed_loads_as_an_ordinary_speis_learner(tmp_path: Any) -> None:
    learners = [make_learner(OBS, ACT, seed=s) for s in (0, 1)]
    group = SPEIS.seed_batch(learners)
    for u in range(5):
        group.update([_batch(u, False), _batch(50 + u, False)])
    group.sync_learners()
    learners[1].save(tmp_path / "seed1")
    loaded = SPEIS.load(tmp_path / "seed1")
    _close(learners[1], loaded)
    # a loaded learner continues exactly as the batched one does
    twin = SPEIS.seed_batch([make_learner(OBS, ACT, seed=0), loaded])
    b = _batch(99, False)
    single = SPEIS.load(tmp_path / "seed1")
    want = single.update(b)
    got = twin.update([None, b])[1]
    assert got is not None
    assert got["train/critic_loss"] == pytest.approx(want["train/critic_loss"], rel=1e-4)


def test_zeroing_one_seeds_batch_leaves_the_others_unchanged() -> None:
    check_seed_isolation(
        lambda s: make_learner(OBS, ACT, seed=s), lambda u, s: _batch(10 * u + s, False)
    )


def test_unsupported_settings_and_foreign_learners_are_refused() -> None:
    for overrides, name in [
        ({"subgoal": SubgoalConfig(hidden_sizes=(16, 16), components=2)}, "subgoal.components"),
        ({"subgoal": SubgoalConfig(hidden_sizes=(16, 16), baseline="samples")}, "subgoal.baseline"),
        ({"entropy_target": -2.0}, "entropy_target"),
    ]:
        with pytest.raises(ValueError, match=f"seed-batched SPEIS supports {name}"):
            SPEIS.seed_batch([make_learner(OBS, ACT, seed=s, **overrides) for s in (0, 1)])
    with pytest.raises(ValueError, match="one algorithm and one config"):
        SPEIS.seed_batch(
            [make_learner(OBS, ACT, seed=0), make_learner(OBS, ACT, seed=1, alpha=0.3)]
        )
    with pytest.raises(ValueError, match="SeedBatch batches SAC and SACLag learners, got SPEIS"):
        SeedBatch([make_learner(OBS, ACT, seed=0)])
    group = SPEIS.seed_batch([make_learner(OBS, ACT, seed=s) for s in (0, 1)])
    no_samples = dataclasses.replace(_batch(0, False), state_samples=None)
    with pytest.raises(ValueError, match="seed 1: SPEIS needs batch.state_samples"):
        group.update([_batch(1, False), no_samples])
