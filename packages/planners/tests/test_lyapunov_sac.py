"""Lyapunov-SAC: SAC as Lyapunov-RRT's controller, co-learning the twin (the ``planners[lyapunov]``
extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("safe_sac")
torch.set_num_threads(1)

from lyapunov_batches import DIMS, VIEW, batch, flat  # noqa: E402

from planners.lyapunov.sac_learner import LyapunovSAC, LyapunovSACConfig  # noqa: E402
from safe_sac import Learner  # noqa: E402


def learner(seed: int = 0, **kw: object) -> LyapunovSAC:
    base: dict[str, object] = {
        "view": VIEW,
        "hidden_sizes": (16,),
        "lyapunov_hidden_sizes": (16,),
        "batch_size": 32,
        "learn_alpha": True,
    }
    base.update(kw)
    config = LyapunovSACConfig(**base)  # type: ignore[arg-type]
    return LyapunovSAC(DIMS, config, sink=VIEW.sink(np.zeros((1, 6))), seed=seed)


def test_an_update_steps_the_controller_and_both_twins_and_logs_the_terms() -> None:
    agent = learner()
    assert isinstance(agent, Learner)
    before = [flat(m) for m in (agent.nets.actor, agent.twin, agent.target_twin)]
    metrics = agent.update(batch(0))
    after = [flat(m) for m in (agent.nets.actor, agent.twin, agent.target_twin)]
    assert all(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    assert metrics["train/lyapunov_loss"] == pytest.approx(
        sum(metrics[f"train/lyapunov_{k}"] for k in ("q_fit", "lie_derivative", "sink", "bound")),
        rel=1e-5,
    )
    assert {"train/critic_loss", "train/actor_loss", "train/actor_lyapunov"} <= set(metrics)


def test_the_lyapunov_term_moves_only_the_actor() -> None:
    plain, pulled = learner(actor_coefficient=0.0), learner(actor_coefficient=5.0)
    for agent in (plain, pulled):
        agent.update(batch(0))
    assert not torch.equal(flat(plain.nets.actor), flat(pulled.nets.actor))
    assert torch.equal(flat(plain.nets.critic), flat(pulled.nets.critic))
    assert torch.equal(flat(plain.twin), flat(pulled.twin))


def test_acting_and_v_see_the_relative_state_only() -> None:
    agent = learner()
    rng = np.random.default_rng(0)
    obs, goal = rng.uniform(-1, 1, (2, 4, 6)).astype(np.float32)
    shifted_obs, shifted_goal = obs.copy(), goal.copy()
    shifted_obs[:, :2] += 3.0  # the same relative state: both positions moved alike
    shifted_goal[:, :2] += 3.0
    shifted_goal[:, 5] += 7.0  # a goal column the view does not read
    np.testing.assert_allclose(
        agent.act(obs, goal, deterministic=True),
        agent.act(shifted_obs, shifted_goal, deterministic=True),
        atol=1e-5,
    )
    np.testing.assert_allclose(
        agent.value(obs, goal), agent.value(shifted_obs, shifted_goal), atol=1e-5
    )


def test_checkpoint_round_trip_continues_identically(tmp_path: Path) -> None:
    agent = learner(seed=3)
    for i in range(2):
        agent.update(batch(i))
    agent.save(tmp_path / "lsac")
    loaded = LyapunovSAC.load(tmp_path / "lsac")
    obs, goal = np.random.default_rng(0).uniform(-1, 1, (2, 5, 6)).astype(np.float32)
    for i in range(2):
        assert agent.update(batch(10 + i)) == loaded.update(batch(10 + i))
    np.testing.assert_array_equal(
        agent.act(obs, goal, deterministic=True), loaded.act(obs, goal, deterministic=True)
    )
    np.testing.assert_array_equal(agent.value(obs, goal), loaded.value(obs, goal))


def test_the_controller_loader_picks_the_class_and_refuses_foreign_files(tmp_path: Path) -> None:
    from planners.lyapunov.controllers import load_lyapunov_controller

    agent = learner(seed=1)
    agent.save(tmp_path / "controller")
    loaded = load_lyapunov_controller(tmp_path / "controller")
    assert isinstance(loaded, LyapunovSAC)
    obs, goal = np.random.default_rng(0).uniform(-1, 1, (2, 3, 6)).astype(np.float32)
    np.testing.assert_array_equal(loaded.value(obs, goal), agent.value(obs, goal))
    doc = (tmp_path / "controller.json").read_text()
    (tmp_path / "foreign.json").write_text(doc.replace("learner/lyapunov_sac", "learner/sac"))
    with pytest.raises(ValueError, match="kind"):
        load_lyapunov_controller(tmp_path / "foreign")
    (tmp_path / "broken.json").write_text(doc[: len(doc) // 2])
    with pytest.raises(ValueError, match="broken.json"):
        load_lyapunov_controller(tmp_path / "broken")
    with pytest.raises(ValueError, match="missing.json"):
        load_lyapunov_controller(tmp_path / "missing")
