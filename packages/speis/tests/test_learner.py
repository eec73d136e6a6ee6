"""The SPEIS learner: updates, the safety switch, checkpoints, inference."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from speis_strategies import EnvDims, hand_batch, make_learner, small_config

from safe_sac import SAC, Learner, SACConfig
from safe_sac.lagrange import inverse_softplus
from speis import (
    FAMILIES,
    PRESETS,
    SPEIS,
    LagrangianPolicyValue,
    PolicyValue,
    SPEISConfig,
    get_preset,
    preset_for,
)


def _params(learner: SPEIS) -> list[torch.Tensor]:
    mods = [learner.nets.actor, learner.nets.critic, learner.target_actor, learner.subgoal_policy]
    return [p.detach().clone() for m in mods for p in m.parameters()]


def test_is_a_learner_and_requests_subgoal_candidates() -> None:
    learner = make_learner()
    assert isinstance(learner, Learner)
    assert learner.batch_request.state_samples == learner.batch_request.batch_size == 8


@pytest.mark.parametrize("safety", [True, False])
def test_update_returns_finite_namespaced_metrics(safety: bool) -> None:
    learner = make_learner(safety=safety)
    before = _params(learner)
    metrics = learner.update(hand_batch(8, 5, 2))
    assert all(k.startswith(("train/", "subgoal/")) for k in metrics)
    assert all(math.isfinite(v) for v in metrics.values())
    for key in ("train/kl", "train/actor_loss", "train/critic_loss", "subgoal/loss"):
        assert key in metrics
    assert ("train/lambda" in metrics) is safety
    assert ("train/cost_critic_loss" in metrics) is safety
    after = _params(learner)
    assert all(not torch.equal(a, b) for a, b in zip(before, after, strict=True))


def test_safety_off_has_no_cost_critic_and_no_multiplier() -> None:
    learner = make_learner(safety=False)
    assert learner.nets.cost_heads == 0
    assert learner.constraint is None
    learner.update(hand_batch(8, 5, 2))
    learner.on_env_steps(10_000)
    assert learner.on_epoch_end(50.0) == {}
    tensors, meta = learner.state_dict()
    assert not any(k.startswith("lagrange.") for k in tensors)
    assert "lagrange" not in meta


@given(st.integers(0, 10_000))
def test_safety_off_ignores_costs_and_safety_on_does_not(seed: int) -> None:
    """Two batches that differ only in cost: identical updates without safety, different with."""
    a = hand_batch(8, 5, 2, seed=seed, cost_p=0.0)
    b = dataclasses.replace(a, cost=torch.ones(8))
    for safety in (False, True):
        la, lb = make_learner(safety=safety), make_learner(safety=safety)
        for _ in range(2):
            la.update(a)
            lb.update(b)
        same = all(torch.equal(x, y) for x, y in zip(_params(la), _params(lb), strict=True))
        assert same is (not safety)


def test_per_step_lambda_rule_moves_lambda_every_k_steps() -> None:
    learner = make_learner(lambda_interval_steps=10, lambda_lr=0.5)
    batch = dataclasses.replace(hand_batch(8, 5, 2), cost=torch.ones(8))
    lam0 = float(learner.constraint.value)
    learner.update(batch)
    assert float(learner.constraint.value) == lam0  # not due yet
    learner.on_env_steps(10)
    learner.update(batch)
    assert learner.constraint.updates == 1
    assert float(learner.constraint.value) != lam0


@given(st.booleans(), st.integers(0, 2**16))
def test_updates_without_a_lambda_step_skip_q_cost_and_learn_the_same(safety, seed) -> None:  # type: ignore[no-untyped-def]
    """Updates with no λ step due compute the critics without Q_c(s, π(s)); the parameters
    come out bit-identical to computing it every update."""
    import speis.learner as speis_learner

    cheap = make_learner(seed=seed % 1000, safety=safety, lambda_interval_steps=10)
    full = make_learner(seed=seed % 1000, safety=safety, lambda_interval_steps=10)
    batches = [hand_batch(8, 5, 2, seed=seed + i) for i in range(4)]
    asked: list[bool] = []
    original = speis_learner.compute_critic_losses

    def always_full(*args, **kwargs):  # type: ignore[no-untyped-def]
        asked.append(kwargs.pop("policy_cost"))
        return original(*args, policy_cost=True, **kwargs)

    for i, batch in enumerate(batches):
        for learner in (cheap, full):
            learner.on_env_steps(10 * (i // 2))  # a λ step falls due before update 2
        cheap.update(batch)
        speis_learner.compute_critic_losses = always_full
        try:
            full.update(batch)
        finally:
            speis_learner.compute_critic_losses = original
    assert asked == [False, False, safety, False]  # q_cost only where the λ step reads it
    assert (cheap.constraint is None) is (full.constraint is None) is (not safety)
    if cheap.constraint is not None and full.constraint is not None:
        assert cheap.constraint.updates == full.constraint.updates == 1
        assert torch.equal(cheap.constraint.value, full.constraint.value)
    assert all(torch.equal(x, y) for x, y in zip(_params(cheap), _params(full), strict=True))


def test_inference_is_one_actor_forward_pass() -> None:
    learner = make_learner()
    calls: dict[str, int] = {"actor": 0, "target": 0, "subgoal": 0, "critic": 0}

    def hook(name: str):  # type: ignore[no-untyped-def]
        def count(*_: object) -> None:
            calls[name] += 1

        return count

    learner.nets.actor.net.register_forward_hook(hook("actor"))
    learner.target_actor.net.register_forward_hook(hook("target"))
    learner.subgoal_policy.register_forward_hook(hook("subgoal"))
    learner.nets.critic.register_forward_hook(hook("critic"))
    action = learner.act(
        np.zeros((1, 5), np.float32), np.ones((1, 5), np.float32), deterministic=True
    )
    assert action.shape == (1, 2) and np.all(np.abs(action) <= 1.0)
    assert calls == {"actor": 1, "target": 0, "subgoal": 0, "critic": 0}


@pytest.mark.parametrize("safety", [True, False])
def test_save_load_round_trip_resumes_bit_exactly(tmp_path, safety: bool) -> None:  # type: ignore[no-untyped-def]
    learner = make_learner(safety=safety)
    for i in range(3):
        learner.on_env_steps(10 * (i + 1))
        learner.update(hand_batch(8, 5, 2, seed=i))
    learner.save(tmp_path / "ck")
    assert (tmp_path / "ck.safetensors").is_file() and (tmp_path / "ck.json").is_file()
    loaded = SPEIS.load(tmp_path / "ck")
    assert loaded.config == learner.config
    assert all(torch.equal(x, y) for x, y in zip(_params(learner), _params(loaded), strict=True))
    batch = hand_batch(8, 5, 2, seed=99)
    learner.on_env_steps(40)
    loaded.on_env_steps(40)
    assert learner.update(batch) == loaded.update(batch)
    assert all(torch.equal(x, y) for x, y in zip(_params(learner), _params(loaded), strict=True))


def test_load_rejects_foreign_and_mismatched_checkpoints(tmp_path) -> None:  # type: ignore[no-untyped-def]
    SAC(EnvDims(5, 5, 2), SACConfig(hidden_sizes=(8,))).save(tmp_path / "sac")
    with pytest.raises(ValueError, match="learner/sac"):
        SPEIS.load(tmp_path / "sac")
    with pytest.raises(ValueError, match="does not exist"):
        SPEIS.load(tmp_path / "missing")
    on = make_learner(safety=True)
    tensors, meta = on.state_dict()
    off = make_learner(safety=False)
    with pytest.raises(ValueError, match="safety"):
        off.load_state_dict(tensors, meta)


def test_rejects_goals_not_in_state_layout_and_missing_candidates() -> None:
    with pytest.raises(ValueError, match="goal_dim must equal obs_dim"):
        SPEIS(EnvDims(5, 3, 2), small_config())
    learner = make_learner()
    with pytest.raises(ValueError, match="state_samples"):
        learner.update(dataclasses.replace(hand_batch(8, 5, 2), state_samples=None))


def test_config_validation_and_json_round_trip() -> None:
    with pytest.raises(ValueError, match="learn_alpha"):
        SPEISConfig(learn_alpha=True)
    with pytest.raises(ValueError, match="prior_samples"):
        SPEISConfig(prior_samples=0)
    with pytest.raises(ValueError, match="prior_tau"):
        SPEISConfig(prior_tau=1.5)
    cfg = small_config(safety=False, prior_tau=0.01)
    assert SPEISConfig.from_json(cfg.to_json()) == cfg
    with pytest.raises(ValueError, match="unknown"):
        SPEISConfig.from_json({**cfg.to_json(), "entropy": 1})


def test_presets_carry_the_paper_and_code_values_with_sources() -> None:
    assert set(PRESETS) == {
        "safety-gym/paper",
        "safety-gym/authors-code",
        "polamp/paper",
        "polamp/authors-code",
    }
    expected = {  # (alpha, temperature, K)
        "safety-gym/paper": (0.5, 0.05, 20),
        "safety-gym/authors-code": (0.05, 0.05, 20),
        "polamp/paper": (0.5, 0.29, 10),
        "polamp/authors-code": (1.76, 0.29, 10),
    }
    for name, (alpha, temperature, k) in expected.items():
        preset = get_preset(name)
        cfg = preset.config
        assert (cfg.alpha, cfg.subgoal.temperature, cfg.prior_samples) == (alpha, temperature, k)
        if name == "polamp/authors-code":  # ris_train_polamp_env.py: d 5, raw λ 1.0
            assert cfg.cost_limit == 5.0
            assert cfg.lambda_init == pytest.approx(math.log1p(math.e))
        else:
            assert (cfg.cost_limit, cfg.lambda_init) == (3.0, 0.5)
        assert preset.sources["alpha"] == ("paper" if preset.source == "paper" else "authors' code")
    with pytest.raises(ValueError, match="valid"):
        get_preset("doggo")


def test_preset_for_takes_the_env_family() -> None:
    for family in FAMILIES:
        assert preset_for(family) is get_preset(f"{family}/authors-code")
        assert preset_for(family, "paper") is get_preset(f"{family}/paper")
        assert preset_for(family).family == family
    with pytest.raises(ValueError, match="unknown env family 'doggo'"):
        preset_for("doggo")
    with pytest.raises(ValueError, match="unknown preset source 'blog'"):
        preset_for("polamp", "blog")


@given(lam=st.floats(0.01, 5.0), seed=st.integers(0, 50), agg=st.sampled_from(["min", "max"]))
def test_lagrangian_subgoal_value_is_the_reward_value_minus_lambda_times_cost(
    lam: float, seed: int, agg: str
) -> None:
    learner = make_learner(subgoal_value="lagrangian", cost_aggregation=agg, seed=seed)
    with torch.no_grad():
        learner.constraint.multiplier.raw.fill_(inverse_softplus(lam))
    batch = hand_batch(6, 5, 2, seed=seed)
    nets = learner.nets
    with torch.no_grad():
        x = torch.cat((batch.obs, batch.goal), dim=-1)
        mean, _ = nets.actor.distribution_params(x)
        q = nets.critic(x, torch.tanh(mean))
        n = nets.reward_heads
        cost = q[n:].amax(0) if agg == "max" else q[n:].amin(0)
        got = learner.value_function(batch.obs, batch.goal)
        reward_only = PolicyValue(nets)(batch.obs, batch.goal)
    assert float(learner.constraint.value) == pytest.approx(lam, rel=1e-5)
    assert torch.allclose(got, q[:n].amin(0) - lam * cost, atol=1e-5)
    assert torch.allclose(reward_only, q[:n].amin(0), atol=1e-6)


def test_lagrangian_subgoal_value_trains_round_trips_and_needs_safety(tmp_path) -> None:  # type: ignore[no-untyped-def]
    learner = make_learner(subgoal_value="lagrangian")
    assert isinstance(learner.value_function, LagrangianPolicyValue)
    assert isinstance(make_learner().value_function, PolicyValue)
    metrics = learner.update(hand_batch(8, 5, 2))
    assert all(math.isfinite(v) for v in metrics.values())
    learner.save(tmp_path / "ck")
    loaded = SPEIS.load(tmp_path / "ck")
    assert loaded.config.subgoal_value == "lagrangian"
    assert isinstance(loaded.value_function, LagrangianPolicyValue)
    with pytest.raises(ValueError, match="needs safety=True"):
        small_config(subgoal_value="lagrangian", safety=False)
    with pytest.raises(ValueError, match="subgoal_value must be"):
        small_config(subgoal_value="cost")


@pytest.mark.parametrize(("target", "grows"), [(50.0, True), (-50.0, False)])
def test_entropy_coefficient_follows_sacs_rule_and_round_trips(  # type: ignore[no-untyped-def]
    tmp_path, target: float, grows: bool
) -> None:
    """β grows while the entropy is under the target, shrinks while it is over it."""
    learner = make_learner(entropy_target=target, entropy_lr=0.05)
    assert learner.entropy_coef is not None
    before = float(learner.entropy_coef)
    metrics: dict[str, float] = {}
    for i in range(5):
        metrics = learner.update(hand_batch(8, 5, 2, seed=i))
    after = float(learner.entropy_coef)
    assert (after > before) if grows else (after < before)
    assert metrics["train/entropy_coef"] == pytest.approx(after, rel=1e-6)
    learner.save(tmp_path / "ck")
    loaded = SPEIS.load(tmp_path / "ck")
    assert loaded.entropy_coef is not None and float(loaded.entropy_coef) == after
    batch = hand_batch(8, 5, 2, seed=99)
    assert learner.update(batch) == loaded.update(batch)


def test_entropy_floor_is_off_by_default_and_validated() -> None:
    learner = make_learner()
    assert learner.entropy_coef is None and "entropy" not in learner._optimizers()
    assert "train/entropy_coef" not in learner.update(hand_batch(8, 5, 2))
    with pytest.raises(ValueError, match="entropy_target must be"):
        small_config(entropy_target=math.inf)
    with pytest.raises(ValueError, match="entropy_coef_init must be"):
        small_config(entropy_target=-2.0, entropy_coef_init=0.0)
    with pytest.raises(ValueError, match="entropy_lr must be"):
        small_config(entropy_target=-2.0, entropy_lr=-1.0)


@pytest.mark.parametrize("safety", [True, False])
def test_gradient_clipping_applies_to_the_speis_actor_and_critics(safety: bool) -> None:
    batch = hand_batch(8, 5, 2)
    plain = make_learner(safety=safety)
    raw = plain.update(batch)
    clipped = make_learner(safety=safety, actor_max_grad_norm=1e-3, critic_max_grad_norm=1e-3)
    metrics = clipped.update(batch)
    assert "train/actor_grad_norm" not in raw and "train/critic_grad_norm" not in raw
    for name in ("actor", "critic"):
        assert metrics[f"train/{name}_grad_norm"] > 1e-3
        module = getattr(clipped.nets, name)
        grads = torch.cat([p.grad.reshape(-1) for p in module.parameters() if p.grad is not None])
        assert float(torch.linalg.vector_norm(grads)) == pytest.approx(1e-3, rel=1e-3)
    # the critic step comes first, so the critic loss is that of the same parameters
    assert metrics["train/critic_loss"] == raw["train/critic_loss"]


@given(interval=st.integers(1, 4), updates=st.integers(1, 9))
def test_subgoal_policy_steps_every_nth_update(interval: int, updates: int) -> None:
    """``subgoal_update_interval`` N: π^H steps on updates 0, N, 2N, ... and only then; the
    other updates leave its weights as they were and log no ``subgoal/`` metrics."""
    learner = make_learner(subgoal_update_interval=interval)
    for i in range(updates):
        before = [p.detach().clone() for p in learner.subgoal_policy.parameters()]
        metrics = learner.update(hand_batch(8, 5, 2, seed=i))
        after = list(learner.subgoal_policy.parameters())
        stepped = i % interval == 0
        assert ("subgoal/loss" in metrics) is stepped
        moved = any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
        assert moved is stepped
    assert learner.subgoal_trainer.num_updates == -(-updates // interval)


def test_subgoal_update_interval_is_validated_and_round_trips() -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="subgoal_update_interval"):
            SPEISConfig(subgoal_update_interval=bad)  # type: ignore[arg-type]
    cfg = small_config(subgoal_update_interval=3)
    assert SPEISConfig.from_json(cfg.to_json()) == cfg
    old = {k: v for k, v in cfg.to_json().items() if k != "subgoal_update_interval"}
    assert SPEISConfig.from_json(old).subgoal_update_interval == 1  # configs of earlier releases
