"""safe_sac.testing's checks fail on the faults they are for."""

from __future__ import annotations

from typing import Any

import pytest
import torch

from safe_sac.learner import TrainBatch
from safe_sac.testing import check_seed_isolation, zeroed


def _batch(u: int, s: int) -> TrainBatch:
    g = torch.Generator().manual_seed(100 * u + s)
    return TrainBatch(
        obs=torch.randn(4, 3, generator=g),
        action=torch.randn(4, 2, generator=g),
        reward=torch.randn(4, generator=g),
        cost=torch.randn(4, generator=g),
        next_obs=torch.randn(4, 3, generator=g),
        goal=torch.randn(4, 2, generator=g),
        terminated=torch.zeros(4),
        truncated=torch.zeros(4),
    )


class _Toy:
    """A learner with one weight; its group's ``mix`` says how much of the other seeds' batches
    leaks into each seed's step (0: isolated) and ``gain`` how much a batch moves the weight."""

    mix = 0.0
    gain = 1.0

    def __init__(self, seed: int) -> None:
        self.w = torch.full((2,), float(seed))

    def state_dict(self) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        return {"actor.net.weights.0": self.w.clone()}, {}

    @classmethod
    def seed_batch(cls, learners: list[_Toy]) -> Any:
        return _Group(learners, cls.mix, cls.gain)


class _Group:
    def __init__(self, learners: list[_Toy], mix: float, gain: float) -> None:
        self.learners, self.mix, self.gain = learners, mix, gain

    def update(self, batches: list[TrainBatch]) -> None:
        steps = [b.obs.mean() for b in batches]
        total = sum(steps)
        for learner, step in zip(self.learners, steps, strict=True):
            learner.w = learner.w + self.gain * (step + self.mix * (total - step))

    def sync_learners(self) -> None:
        pass


def test_zeroed_keeps_missing_fields_missing() -> None:
    z = zeroed(_batch(0, 0))
    assert float(z.obs.abs().sum()) == 0.0 and z.discount is None


def test_an_isolated_batch_passes_and_a_leaking_or_inert_one_fails() -> None:
    check_seed_isolation(_Toy, _batch)

    class Leaky(_Toy):
        mix = 0.1

    with pytest.raises(AssertionError, match="seed 0 changed"):
        check_seed_isolation(Leaky, _batch)

    class Inert(_Toy):
        gain = 0.0

    with pytest.raises(AssertionError, match="did not change"):
        check_seed_isolation(Inert, _batch)
    with pytest.raises(ValueError, match="at least 2 seeds"):
        check_seed_isolation(_Toy, _batch, seeds=(0,))
    with pytest.raises(KeyError, match="probe 'nope'"):
        check_seed_isolation(_Toy, _batch, probe="nope")
