"""Gradient clipping (``actor_max_grad_norm`` / ``critic_max_grad_norm``) of SAC and SAC-Lag."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from safe_sac_strategies import random_batch

from safe_sac import SAC, SACConfig, SACLag, SACLagConfig
from safe_sac.learner import EnvDims

DIMS = EnvDims(3, 3, 2)


def grad_norm(module: torch.nn.Module) -> float:
    grads = [p.grad.reshape(-1) for p in module.parameters() if p.grad is not None]
    return float(torch.linalg.vector_norm(torch.cat(grads)))


@settings(max_examples=10, deadline=None)
@given(
    lag=st.booleans(),
    actor_limit=st.sampled_from([None, 1e-3, 0.5, 1e6]),
    critic_limit=st.sampled_from([None, 1e-3, 0.5, 1e6]),
    seed=st.integers(0, 1000),
)
def test_clipping_bounds_the_stepped_gradient_and_reports_the_raw_norm(
    lag: bool, actor_limit: float | None, critic_limit: float | None, seed: int
) -> None:
    cls, cfg_cls = (SACLag, SACLagConfig) if lag else (SAC, SACConfig)
    clipped = cls(
        DIMS,
        cfg_cls(
            hidden_sizes=(8,),
            batch_size=8,
            actor_max_grad_norm=actor_limit,
            critic_max_grad_norm=critic_limit,
        ),
        seed=seed,
    )
    plain = cls(DIMS, cfg_cls(hidden_sizes=(8,), batch_size=8), seed=seed)
    batch = random_batch(8, 3, 3, 2, seed=seed)
    metrics = clipped.update(batch)
    reference = plain.update(batch)
    for name, limit in (("actor", actor_limit), ("critic", critic_limit)):
        key = f"train/{name}_grad_norm"
        module = getattr(clipped.nets, name)
        raw = grad_norm(getattr(plain.nets, name))  # same seed and batch: the unclipped gradient
        if limit is None:
            assert key not in metrics
            assert grad_norm(module) == pytest.approx(raw, rel=1e-6)
        else:
            assert metrics[key] == pytest.approx(raw, rel=1e-5)
            assert grad_norm(module) == pytest.approx(min(raw, limit), rel=1e-4)
    # the losses of the first update do not depend on clipping (it acts after them)
    assert metrics["train/critic_loss"] == reference["train/critic_loss"]


def test_clipping_changes_the_step_only_when_it_binds() -> None:
    batch = random_batch(8, 3, 3, 2, seed=3)
    runs = {}
    for limit in (None, 1e9, 1e-4):
        learner = SAC(DIMS, SACConfig(hidden_sizes=(8,), batch_size=8, actor_max_grad_norm=limit))
        for _ in range(3):
            learner.update(batch)
        runs[limit] = [p.detach().clone() for p in learner.nets.actor.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(runs[None], runs[1e9], strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(runs[None], runs[1e-4], strict=True))


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan, True, "2"])
@pytest.mark.parametrize("name", ["actor_max_grad_norm", "critic_max_grad_norm"])
def test_bad_limits_name_the_field(name: str, bad: object) -> None:
    with pytest.raises(ValueError, match=f"{name} must be None or a finite number > 0"):
        SACConfig(**{name: bad})  # type: ignore[arg-type]


def test_old_config_json_without_the_fields_loads() -> None:
    data = SACConfig().to_json()
    del data["actor_max_grad_norm"], data["critic_max_grad_norm"]
    cfg = SACConfig.from_json(data)
    assert cfg.actor_max_grad_norm is None and cfg.critic_max_grad_norm is None
    assert (
        SACConfig.from_json(SACConfig(critic_max_grad_norm=6.0).to_json()).critic_max_grad_norm
        == 6.0
    )
