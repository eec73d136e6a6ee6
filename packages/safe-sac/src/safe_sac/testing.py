"""Checks for code that joins safe-sac, in the spirit of ``numpy.testing``: a new learner whose
class names a seed batch (the ``seed_batch`` classmethod that
:class:`~safe_sac.seed_trainer.SeedBatchTrainer` looks for) runs these in its own tests.

    from safe_sac.testing import check_seed_isolation

    check_seed_isolation(lambda seed: MyLearner(dims, config, seed=seed), my_batch)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import torch

from safe_sac.learner import TrainBatch


def zeroed(batch: TrainBatch) -> TrainBatch:
    """``batch`` with every tensor multiplied by 0 (the fields that are None stay None)."""
    fields = {f.name: getattr(batch, f.name) for f in dataclasses.fields(TrainBatch)}
    return dataclasses.replace(batch, **{k: v * 0 for k, v in fields.items() if v is not None})


def _tensors(learner: Any) -> dict[str, torch.Tensor]:
    tensors, _ = learner.state_dict()
    return dict(tensors)


def check_seed_isolation(
    make_learner: Callable[[int], Any],
    batch: Callable[[int, int], TrainBatch],
    *,
    updates: int = 10,
    seeds: Sequence[int] = (0, 1, 2),
    probe: str = "actor.net.weights.0",
) -> None:
    """Assert that the seeds of a seed batch share nothing but the arithmetic.

    Two groups of ``make_learner(seed)`` for ``seeds`` are batched by their class's
    ``seed_batch`` and updated ``updates`` times on the same batches (``batch(update, seed)``,
    called once per pair), except that in the second group the second seed's batches are
    :func:`zeroed`. Every other seed must end bit-identical across the groups, and the second
    seed's ``probe`` tensor must differ (else the check could not fail).
    """
    if len(seeds) < 2:
        raise ValueError(f"seeds must name at least 2 seeds, got {list(seeds)}")
    plain = [make_learner(s) for s in seeds]
    other = [make_learner(s) for s in seeds]
    a = type(plain[0]).seed_batch(plain)
    b = type(other[0]).seed_batch(other)
    for u in range(updates):
        batches = [batch(u, s) for s in seeds]
        a.update(batches)
        b.update([zeroed(x) if i == 1 else x for i, x in enumerate(batches)])
    a.sync_learners()
    b.sync_learners()
    for i, seed in enumerate(seeds):
        if i == 1:
            continue
        ta, tb = _tensors(plain[i]), _tensors(other[i])
        changed = [k for k in ta if not torch.equal(ta[k], tb[k])]
        assert not changed, (
            f"seed {seed} changed when another seed's batches were zeroed: {changed}"
        )
    pa, pb = _tensors(plain[1]), _tensors(other[1])
    if probe not in pa:
        raise KeyError(f"probe {probe!r} is not a tensor of the learner's state_dict")
    assert not torch.equal(pa[probe], pb[probe]), (
        f"seed {seeds[1]}'s {probe} did not change when its batches were zeroed"
    )
