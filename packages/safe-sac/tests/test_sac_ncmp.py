"""SAC-NCMP: exact losses on hand-made critics (every sign), Δ = 1 is SAC, targets, checkpoint
round trip and an exact resume through the shared trainer."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import random_batch
from safe_sac_testenvs import CountingEnv, counting_config, counting_vec

from safe_sac import SAC, SACNCMP, EnvDims, SACConfig, SACNCMPConfig, compute_losses
from safe_sac.sac_ncmp import risk_hinge
from safe_sac.trainer import OffPolicyTrainer

DIMS = EnvDims(3, 3, 2)
TINY = SACNCMPConfig(hidden_sizes=(8,), batch_size=16)


def constant_critics(learner: SACNCMP, online: list[float], target: list[float]) -> None:
    """Make every head of the critic (reward heads, then risk heads) a constant."""
    with torch.no_grad():
        for critic, values in ((learner.nets.critic, online), (learner.nets.target_critic, target)):
            critic.weights[-1].zero_()
            critic.biases[-1].copy_(torch.tensor(values).view(-1, 1, 1))


@pytest.mark.parametrize("target", ["chance", "clamped", "additive_entropy"])
@pytest.mark.parametrize(("risk", "hinge"), [([0.5, 0.7], 2.0), ([0.1, 0.2], 0.0)])
def test_exact_losses_with_constant_critics(target: str, risk: list[float], hinge: float) -> None:
    """actor = α log π − min Q + κ relu(min R − Δ); y_R per target; any flipped sign fails."""
    cfg = dataclasses.replace(TINY, risk_target=target, risk_bound=0.3, risk_coeff=10.0, alpha=0.5)  # type: ignore[arg-type]
    learner = SACNCMP(DIMS, cfg, seed=0)
    constant_critics(learner, [1.0, 2.0, *risk], [-3.0, -4.0, 0.25, 0.75])
    batch = random_batch(32, 3, 3, 2, seed=1, terminal_frac=0.5)
    state = learner.generator.get_state()
    losses = learner.compute_losses(batch)
    # replay the two policy draws (a' ~ π(s'), then a ~ π(s)) to know log π(a'|s')
    learner.generator.set_state(state)
    delta = torch.full((32, 1), 0.3)
    next_x = torch.cat((batch.next_obs, batch.goal, delta), -1)
    _, next_log_pi = learner.nets.actor(next_x, generator=learner.generator)
    _, log_pi = learner.nets.actor(
        torch.cat((batch.obs, batch.goal, delta), -1), generator=learner.generator
    )
    assert losses.actor is not None and losses.cost_critic is not None
    torch.testing.assert_close(losses.actor, (0.5 * log_pi).mean() - 1.0 + hinge)
    bootstrap = 0.99 * (1.0 - batch.terminated)
    y_r = batch.reward + bootstrap * (-4.0 - 0.5 * next_log_pi)
    torch.testing.assert_close(
        losses.critic, 0.5 * (((1.0 - y_r) ** 2).mean() + ((2.0 - y_r) ** 2).mean())
    )
    c = batch.cost
    y_risk = {
        "chance": c + (1.0 - c) * bootstrap * 0.25,
        "clamped": (c + bootstrap * 0.25).clamp_min(0.0),
        "additive_entropy": c + bootstrap * (0.25 - 0.5 * next_log_pi),
    }[target]
    want = 0.5 * (((risk[0] - y_risk) ** 2).mean() + ((risk[1] - y_risk) ** 2).mean())
    torch.testing.assert_close(losses.cost_critic, want)
    assert losses.q_cost is not None
    torch.testing.assert_close(losses.q_cost, torch.tensor(min(risk)))
    assert float(learner.hinge_active) == (1.0 if hinge else 0.0)


def test_the_hinge_lowers_the_policys_risk() -> None:
    """The actor's gradient step moves the action towards lower predicted risk."""
    cfg = dataclasses.replace(
        TINY, risk_bound=0.0, risk_coeff=100.0, alpha=0.0, actor_lr=1e-2, critic_lr=1e-9
    )
    learner = SACNCMP(DIMS, cfg, seed=3)
    with torch.no_grad():  # reward critics flat, risk critics R = 0.5 + 0.4 a_0 (below 1)
        for critic in (learner.nets.critic, learner.nets.target_critic):
            for p in critic.flat_params():
                p.zero_()
            hidden = critic.hidden0
            critic.weights[1][0, 2 * hidden :].fill_(1.0)  # risk heads' unit j sees a_0
            critic.weights[-1][2:].fill_(0.4 / hidden)
            critic.biases[-1][2:].fill_(0.5)
            critic.biases[0][2 * hidden :].fill_(1.0)  # relu(1 + a_0) = 1 + a_0 on (-1, 1)
            critic.biases[-1][2:] -= 0.4
    obs, goal = np.zeros((64, 3), np.float32), np.zeros((64, 3), np.float32)
    before = learner.act(obs, goal, deterministic=True)[:, 0].mean()
    for i in range(30):
        learner.update(random_batch(16, 3, 3, 2, seed=i))
    after = learner.act(obs, goal, deterministic=True)[:, 0].mean()
    assert after < before - 0.3


def _copy_into_sac(ncmp: SACNCMP) -> SAC:
    """A SAC learner with ``ncmp``'s actor, reward heads, α and noise stream."""
    sac = SAC(
        DIMS,
        SACConfig(**{f.name: getattr(ncmp.config, f.name) for f in dataclasses.fields(SACConfig)}),
        seed=9,
    )
    heads = ncmp.nets.reward_heads
    with torch.no_grad():
        sac.nets.actor.load_state_dict(ncmp.nets.actor.state_dict())
        for dst, src in (
            (sac.nets.critic, ncmp.nets.critic),
            (sac.nets.target_critic, ncmp.nets.target_critic),
        ):
            for d, s in zip(dst.flat_params(), src.head_params(heads), strict=True):
                d.copy_(s)
        sac.core.log_alpha.copy_(ncmp.core.log_alpha)
    sac.generator.set_state(ncmp.generator.get_state())
    return sac


@pytest.mark.parametrize("learn_alpha", [False, True])
def test_bound_one_is_sac_exactly(learn_alpha: bool) -> None:
    """Δ = 1 with the chance target (and no Δ input): SAC's losses on the same batch."""
    cfg = dataclasses.replace(
        TINY, risk_bound=1.0, condition_on_bound=False, learn_alpha=learn_alpha, risk_coeff=20.0
    )
    ncmp = SACNCMP(DIMS, cfg, seed=4)
    for i in range(3):  # trained a little, so that R(s, a) is no constant
        ncmp.update(random_batch(16, 3, 3, 2, seed=i))
    with torch.no_grad():  # risk heads that predict above the bound: R ≥ 1 is clipped to 1
        ncmp.nets.critic.biases[-1][2:] += 5.0
    sac = _copy_into_sac(ncmp)
    batch = random_batch(16, 3, 3, 2, seed=7)
    ours, theirs = ncmp.compute_losses(batch), sac.compute_losses(batch)
    for name in ("critic", "actor", "alpha", "log_prob", "q_reward"):
        a, b = getattr(ours, name), getattr(theirs, name)
        assert (a is None) == (b is None)
        if a is not None:
            torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-6)
    # the hinge is zero with no gradient: the actor's gradient equals SAC's
    actor_grads = []
    for learner, losses in ((ncmp, ours), (sac, theirs)):
        assert losses.actor is not None
        learner.nets.actor.zero_grad()
        losses.actor.backward()
        actor_grads.append([p.grad.clone() for p in learner.nets.actor.parameters()])  # type: ignore[union-attr]
    for g1, g2 in zip(*actor_grads, strict=True):
        torch.testing.assert_close(g1, g2, rtol=1e-5, atol=1e-6)


def test_bound_one_with_the_bound_input_is_sac_on_that_input() -> None:
    ncmp = SACNCMP(DIMS, dataclasses.replace(TINY, risk_bound=1.0), seed=5)
    with torch.no_grad():
        ncmp.nets.critic.biases[-1][2:] += 5.0
    batch = random_batch(16, 3, 3, 2, seed=2)
    state = ncmp.generator.get_state()
    ours = ncmp.compute_losses(batch)
    ncmp.generator.set_state(state)
    same = {"generator": ncmp.generator, "actor_condition": torch.ones(16, 1)}
    plain = compute_losses(ncmp.nets, batch, gamma=TINY.gamma, alpha=ncmp.alpha, **same)
    assert torch.equal(ours.actor, plain.actor)  # type: ignore[arg-type]
    assert torch.equal(ours.critic, plain.critic)


def test_acting_sees_the_bound() -> None:
    learner = SACNCMP(DIMS, dataclasses.replace(TINY, risk_bound=0.2), seed=1)
    obs, goal = np.random.default_rng(0).standard_normal((2, 5, 3)).astype(np.float32)
    x = torch.cat((torch.as_tensor(obs), torch.as_tensor(goal), torch.full((5, 1), 0.2)), -1)
    want = learner.nets.actor.sample(x, deterministic=True)
    np.testing.assert_array_equal(learner.act(obs, goal, deterministic=True), want.detach().numpy())
    assert learner.nets.actor.in_dim == 7


@pytest.mark.parametrize("polyak", [True, False])
def test_risk_targets_follow_the_polyak_option(polyak: bool) -> None:
    learner = SACNCMP(DIMS, dataclasses.replace(TINY, risk_target_polyak=polyak), seed=2)
    target = learner.nets.target_critic
    before = [p.clone() for p in target.flat_params()]
    learner.update(random_batch(16, 3, 3, 2, seed=0))
    moved_reward = [
        not torch.equal(a, b)
        for a, b in zip(target.head_params(2), _heads(before, target, 0, 2), strict=True)
    ]
    moved_risk = [
        not torch.equal(a, b)
        for a, b in zip(
            _heads(target.flat_params(), target, 2, 4), _heads(before, target, 2, 4), strict=True
        )
    ]
    assert all(moved_reward)
    assert all(moved_risk) == polyak and any(moved_risk) == polyak


def _heads(params: list[torch.Tensor], critic: Any, lo: int, hi: int) -> list[torch.Tensor]:
    """Heads lo..hi of stacked critic tensors (in ``flat_params`` order)."""
    h = critic.hidden0
    w0, wa, *ws = params[: len(critic.weights)]
    b0, *bs = params[len(critic.weights) :]
    return [
        w0[:, lo * h : hi * h],
        wa[:, lo * h : hi * h],
        *(w[lo:hi] for w in ws),
        b0[lo * h : hi * h],
        *(b[lo:hi] for b in bs),
    ]


@given(
    risk=st.lists(st.floats(-2.0, 3.0), min_size=1, max_size=20),
    bound=st.floats(0.0, 1.0),
    coeff=st.just(0.0) | st.floats(0.01, 50.0),  # (a subnormal κ underflows the product to 0)
    probability=st.booleans(),
)
def test_hinge_properties(risk: list[float], bound: float, coeff: float, probability: bool) -> None:
    r = torch.tensor(risk, dtype=torch.float64)
    h = risk_hinge(r, bound, coeff, probability=probability)
    assert torch.all(h >= 0)
    capped = r.clamp_max(1.0) if probability else r
    assert torch.equal(h == 0, (capped <= bound) | torch.tensor(coeff == 0.0))
    torch.testing.assert_close(h, coeff * (capped - bound).clamp_min(0.0))
    if probability and bound == 1.0:
        assert torch.all(h == 0)


@given(cost=st.floats(0.0, 1.0), nxt=st.floats(0.0, 1.0), gamma=st.floats(0.0, 1.0))
def test_chance_targets_stay_probabilities(cost: float, nxt: float, gamma: float) -> None:
    from safe_sac.sac_losses import _cost_target

    y = _cost_target(
        "chance", torch.tensor(cost), torch.tensor(gamma), torch.tensor(nxt), torch.tensor(0.0)
    )
    assert 0.0 <= float(y) <= 1.0 + 1e-6
    assert float(y) >= cost - 1e-7  # a violation now is counted in full


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("risk_bound", -0.1),
        ("risk_bound", 1.5),
        ("risk_coeff", float("nan")),
        ("risk_critics", 0),
        ("check_samples", 0),
        ("check_noise_scale", -1.0),
        ("unsafe_above", 1.2),
        ("risk_signal", "nope"),
        ("risk_target", "nope"),
        ("check_violation", "nope"),
    ],
)
def test_bad_config_names_the_field(field: str, value: Any) -> None:
    with pytest.raises(ValueError, match=field):
        SACNCMPConfig(**{field: value})


def test_round_trip_continues_identically(tmp_path: Path) -> None:
    cfg = dataclasses.replace(TINY, learn_alpha=True, risk_target_polyak=False)
    learner = SACNCMP(DIMS, cfg, seed=1)
    for i in range(4):
        learner.update(random_batch(16, 3, 3, 2, seed=i))
    learner.save(tmp_path / "ckpt")
    loaded = SACNCMP.load(tmp_path / "ckpt")
    assert loaded.config == cfg and loaded.updates == 4
    obs, goal = np.zeros((4, 3)), np.ones((4, 3))
    np.testing.assert_array_equal(learner.act(obs, goal, True), loaded.act(obs, goal, True))
    batch = random_batch(16, 3, 3, 2, seed=99)
    for _ in range(2):
        assert learner.update(batch) == loaded.update(batch)
    np.testing.assert_array_equal(learner.act(obs, goal), loaded.act(obs, goal))
    with pytest.raises(ValueError, match="sac_ncmp"):
        SAC.load(tmp_path / "ckpt")


class KilledError(Exception):
    pass


def test_killed_run_resumes_exactly(tmp_path: Path) -> None:
    kw: dict[str, Any] = {"total_env_steps": 400, "learning_starts": 60, "eval_interval": 100}
    kw |= {"checkpoint_interval": 150, "epoch_env_steps": 60, "env_name": "counting"}
    config = dataclasses.replace(TINY, risk_signal="env_cost")

    def make(dims: EnvDims, seed: int) -> SACNCMP:
        return SACNCMP(dims, config, seed=seed)

    def trainer(name: str) -> OffPolicyTrainer:
        run = counting_config(tmp_path, run_name=name, **kw)
        return OffPolicyTrainer(counting_vec(2), make, run, eval_env=CountingEnv())

    def kill(t: OffPolicyTrainer) -> None:
        if t.env_steps >= 330:
            raise KilledError

    torch.use_deterministic_algorithms(True)
    try:
        full, part = trainer("full"), trainer("part")
        full.train()
        with pytest.raises(KilledError):
            part.train(callback=kill)
        resumed = OffPolicyTrainer.resume(
            part.run_dir, counting_vec(2), make, eval_env=CountingEnv()
        )
        resumed.train()
    finally:
        torch.use_deterministic_algorithms(False)
    a, _ = full.learner.state_dict()
    b, _ = resumed.learner.state_dict()
    assert sorted(a) == sorted(b) and all(torch.equal(a[k], b[k]) for k in a)
