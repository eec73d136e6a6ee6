"""Lyapunov-TD3 (torch and safe-sac: the ``planners[lyapunov]`` extra) and the obstacle-free,
subgoal-relative views it trains in."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("safe_sac")
torch.set_num_threads(1)  # small nets: threads only add contention (as safe-sac's conftest)

from lyapunov_batches import DIMS, VIEW, batch, flat  # noqa: E402

from planners.lyapunov.learner import LyapunovTD3, LyapunovTD3Config  # noqa: E402
from planners.lyapunov.networks import LyapunovLossConfig  # noqa: E402
from planners.lyapunov.views import (  # noqa: E402
    RelativeView,
    obstacle_free_goal_task_kwargs,
    obstacle_free_polamp_kwargs,
    polamp_view,
)
from safe_sac import EnvDims, Learner  # noqa: E402
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig  # noqa: E402


def config(**kw: object) -> LyapunovTD3Config:
    base: dict[str, object] = {
        "view": VIEW,
        "hidden_sizes": (16,),
        "lyapunov_hidden_sizes": (16,),
        "batch_size": 32,
    }
    base.update(kw)
    return LyapunovTD3Config(**base)  # type: ignore[arg-type]


def learner(seed: int = 0, **kw: object) -> LyapunovTD3:
    return LyapunovTD3(DIMS, config(**kw), sink=VIEW.sink(np.zeros((1, 6))), seed=seed)


def test_an_update_pair_changes_the_controller_and_both_twins() -> None:
    agent = learner()
    assert isinstance(agent, Learner)
    modules = {
        "actor": agent.nets.actor,
        "critic": agent.nets.critic,
        "target_critic": agent.nets.target_critic,
        "twin": agent.twin,
        "target_twin": agent.target_twin,
    }
    before = {k: flat(m) for k, m in modules.items()}
    first = agent.update(batch(0))
    assert not torch.equal(flat(agent.twin), before["twin"])  # the twin steps every update
    assert torch.equal(flat(agent.nets.actor), before["actor"])  # the actor every second one
    assert "train/actor_loss" not in first
    agent.update(batch(1))
    for name, module in modules.items():
        assert not torch.equal(flat(module), before[name]), name


def test_the_loss_terms_are_logged_under_train_keys() -> None:
    agent = learner()
    agent.update(batch(0))
    metrics = agent.update(batch(1))
    assert all(k.startswith("train/") for k in metrics)
    lyapunov = {f"train/lyapunov_{k}" for k in ("loss", "q_fit", "lie_derivative", "sink", "bound")}
    actor = {"train/actor_loss", "train/actor_q_loss", "train/actor_lyapunov", "train/q_pi"}
    assert lyapunov | actor | {"train/critic_loss", "train/actor_lyapunov_on"} <= set(metrics)
    assert metrics["train/lyapunov_loss"] == pytest.approx(
        sum(metrics[f"train/lyapunov_{k}"] for k in ("q_fit", "lie_derivative", "sink", "bound")),
        rel=1e-5,
    )
    # L5 = TD3's −Q plus κ Q_V (q_sigma None: always on)
    assert metrics["train/actor_lyapunov_on"] == 1.0
    assert metrics["train/actor_loss"] == pytest.approx(
        metrics["train/actor_q_loss"] + metrics["train/actor_lyapunov"], rel=1e-5, abs=1e-6
    )


def test_the_lyapunov_term_moves_the_actor() -> None:
    plain, pulled = learner(actor_coefficient=0.0), learner(actor_coefficient=5.0)
    for agent in (plain, pulled):
        agent.update(batch(0))
        agent.update(batch(1))
    assert not torch.equal(flat(plain.nets.actor), flat(pulled.nets.actor))
    # the same first critic and twin steps: only the actor's loss differs
    assert torch.equal(flat(plain.nets.critic), flat(pulled.nets.critic))


def test_checkpoint_round_trip_continues_identically(tmp_path: Path) -> None:
    agent = learner(seed=3)
    for i in range(3):
        agent.update(batch(i))
    agent.save(tmp_path / "ltd3")
    loaded = LyapunovTD3.load(tmp_path / "ltd3")
    obs, goal = np.random.default_rng(0).uniform(-1, 1, (2, 5, 6)).astype(np.float32)
    np.testing.assert_array_equal(agent.value(obs, goal), loaded.value(obs, goal))
    for i in range(3):
        assert agent.update(batch(10 + i)) == loaded.update(batch(10 + i))
    np.testing.assert_array_equal(agent.act(obs, goal), loaded.act(obs, goal))
    np.testing.assert_array_equal(agent.value(obs, goal), loaded.value(obs, goal))
    other = LyapunovTD3(EnvDims(7, 7, 2), config(), sink=VIEW.sink(np.zeros((1, 7))), seed=0)
    with pytest.raises(ValueError, match="env dims"):
        other.load_state_dict(*agent.state_dict())


def test_the_tensor_view_equals_the_numpy_view_and_wraps_angles() -> None:
    agent = learner()
    rng = np.random.default_rng(1)
    obs, goal = rng.uniform(-1, 1, (2, 50, 6)).astype(np.float32)
    expected = VIEW.apply(obs, goal)
    got = agent.relative(torch.as_tensor(obs), torch.as_tensor(goal)).numpy()
    np.testing.assert_allclose(got, expected, atol=1e-6)
    # θ/π = 0.9 and −0.9 are 0.2 apart across ±π, not 1.8
    o, g = np.zeros((1, 6), np.float32), np.zeros((1, 6), np.float32)
    o[0, 2], g[0, 2] = 0.9, -0.9
    assert VIEW.apply(o, g)[0, 2] == pytest.approx(0.2)
    np.testing.assert_array_equal(VIEW.apply(g, g)[0, :3], 0.0)
    with pytest.raises(ValueError, match="distinct"):
        RelativeView(position=(0, 1), keep=(1,))
    with pytest.raises(ValueError, match="position_dims"):
        config(lyapunov=LyapunovLossConfig(position_dims=3))


def test_the_body_frame_view_puts_a_goal_ahead_on_the_first_axis() -> None:
    view = RelativeView(position=(0, 1), keep=(2, 3), heading=(2, 3))
    rng = np.random.default_rng(2)
    theta = rng.uniform(-np.pi, np.pi, 20)
    distance = rng.uniform(0.1, 3.0, 20)
    obs = np.zeros((20, 4), np.float32)
    obs[:, :2] = rng.uniform(-1, 1, (20, 2))
    obs[:, 2], obs[:, 3] = np.cos(theta), np.sin(theta)
    goal = obs.copy()
    ahead = distance[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    goal[:, :2] += ahead
    rel = view.apply(obs, goal)
    np.testing.assert_allclose(rel[:, 0], distance, atol=1e-5)  # straight ahead ...
    np.testing.assert_allclose(rel[:, 1], 0.0, atol=1e-5)  # ... nothing to the side
    left = obs.copy()
    left[:, :2] += distance[:, None] * np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    np.testing.assert_allclose(
        view.apply(obs, left)[:, :2], np.stack([0 * distance, distance], 1), atol=1e-5
    )
    from planners.lyapunov.learner import relative_tensor, view_columns

    columns = view_columns(view, torch.device("cpu"))
    got = relative_tensor(view, columns, torch.as_tensor(obs), torch.as_tensor(goal)).numpy()
    np.testing.assert_allclose(got, rel, atol=1e-6)
    with pytest.raises(ValueError, match="heading"):
        RelativeView(position=(0, 1), heading=(2,))


def test_a_heading_angle_column_and_a_position_scale_give_metres_in_the_robots_frame() -> None:
    # columns: x, y in units of (10 m, 5 m); θ/π; a speed kept as it is
    view = RelativeView(
        position=(0, 1), keep=(3,), heading_angle=2, angle_period=2.0, position_scale=(10.0, 5.0)
    )
    rng = np.random.default_rng(3)
    theta = rng.uniform(-np.pi, np.pi, 20)
    distance = rng.uniform(0.5, 4.0, 20)
    obs = np.zeros((20, 4), np.float32)
    obs[:, :2] = rng.uniform(-0.5, 0.5, (20, 2))
    obs[:, 2], obs[:, 3] = theta / np.pi, rng.uniform(-1, 1, 20)
    goal = obs.copy()
    left = distance[:, None] * np.stack([-np.sin(theta), np.cos(theta)], axis=1)  # metres
    goal[:, :2] += left / np.array([10.0, 5.0])
    rel = view.apply(obs, goal)
    np.testing.assert_allclose(rel[:, 0], 0.0, atol=1e-4)  # nothing ahead ...
    np.testing.assert_allclose(rel[:, 1], distance, rtol=1e-4)  # ... all of it to the left, m
    np.testing.assert_array_equal(rel[:, 2], obs[:, 3])
    from planners.lyapunov.learner import relative_tensor, view_columns

    columns = view_columns(view, torch.device("cpu"))
    got = relative_tensor(view, columns, torch.as_tensor(obs), torch.as_tensor(goal)).numpy()
    np.testing.assert_allclose(got, rel, atol=1e-5)
    for bad, match in [
        ({"heading_angle": 2, "heading": (2, 3)}, "heading_angle"),
        ({"heading_angle": True}, "heading_angle"),
        ({"position_scale": (1.0,)}, "position_scale"),
        ({"position_scale": (1.0, -2.0)}, "position_scale"),
    ]:
        with pytest.raises(ValueError, match=match):
            RelativeView(position=(0, 1), **bad)  # type: ignore[arg-type]


def polamp_env(seed: int = 0) -> gym.Env:  # type: ignore[type-arg]
    kwargs = obstacle_free_polamp_kwargs(np.random.default_rng(seed), tasks=200)
    return gym.make("SafeNav/PolampLevel1-v0", max_episode_steps=100, **kwargs)


def test_the_obstacle_free_polamp_world_has_only_a_corner_block_and_near_goals() -> None:
    kwargs = obstacle_free_polamp_kwargs(np.random.default_rng(0), tasks=200)
    world = kwargs["world"]
    assert world.obstacles.shape == (1, 5) and world.obstacles[0, 3:].max() <= 0.1
    starts = np.array([t.start for t in kwargs["tasks"]])[:, :2]
    goals = np.array([t.goal for t in kwargs["tasks"]])[:, :2]
    assert np.linalg.norm(goals - starts, axis=1).max() <= 5.0 + 1e-9
    env = polamp_env()
    view = polamp_view(env.unwrapped.config)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=0)
    rel = view.apply(obs["observation"], obs["desired_goal"])
    assert rel.shape == (5,)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    pose = np.array(sim.decode_pose_one(obs["observation"]))
    goal = np.array(sim.decode_pose_one(obs["desired_goal"]))
    size = np.array([world.bounds[2] - world.bounds[0], world.bounds[3] - world.bounds[1]])
    np.testing.assert_allclose(rel[:2] * size / 2, goal[:2] - pose[:2], atol=1e-3)
    np.testing.assert_array_equal(view.sink(obs["desired_goal"]), 0.0)  # at rest on the goal
    clearance = [env.step(env.action_space.sample())[4]["clearance"] for _ in range(20)]
    assert min(clearance) > 3.0  # nothing near: the block is in a far corner


def test_pointgoal_without_hazards_has_no_hazard_channels() -> None:
    pytest.importorskip("mujoco")
    from planners.lyapunov.views import goal_task_view
    from safenav_envs.safety_gym.env import SafetyGoalEnv

    env = SafetyGoalEnv("point", **obstacle_free_goal_task_kwargs())
    view = goal_task_view(env.scene.layout)
    obs, _ = env.reset(seed=0)
    assert env.scene.layout["hazards"].stop == env.scene.layout["hazards"].start
    rel = view.apply(obs["observation"], obs["desired_goal"])
    assert view.dim == obs["observation"].shape[0]  # xy replaced by Δxy; no hazard columns
    world = obs["desired_goal"][:2] - obs["observation"][:2]
    assert np.linalg.norm(rel[:2]) == pytest.approx(np.linalg.norm(world), abs=1e-5)  # turned
    plain = goal_task_view(env.scene.layout, body_frame=False)
    np.testing.assert_allclose(
        plain.apply(obs["observation"], obs["desired_goal"])[:2], world, atol=1e-6
    )
    for _ in range(5):
        assert env.step(env.action_space.sample())[4]["cost"] == 0.0


def test_the_shared_trainer_trains_it_on_the_obstacle_free_polamp_env(tmp_path: Path) -> None:
    env = polamp_env()
    view = polamp_view(env.unwrapped.config)  # type: ignore[attr-defined]
    tasks = obstacle_free_polamp_kwargs(np.random.default_rng(0), tasks=200)["tasks"]
    sink = view.sink(
        np.array(
            [
                env.unwrapped.sim.observation_one(  # type: ignore[attr-defined]
                    (*t.goal, 0.0, 0.0),
                    np.zeros(env.unwrapped.config.lidar.n_beams),  # type: ignore[attr-defined]
                )
                for t in tasks[:8]
            ]
        )
    )
    cfg = config(view=view, lyapunov=LyapunovLossConfig(position_dims=2, upper_bound=15.0))

    def make(dims: EnvDims, seed: int) -> LyapunovTD3:
        return LyapunovTD3(dims, cfg, sink=sink, seed=seed)

    envs = gym.vector.SyncVectorEnv([lambda: polamp_env(0), lambda: polamp_env(1)])
    trainer = OffPolicyTrainer(
        envs,
        make,
        TrainerConfig(
            total_env_steps=300,
            learning_starts=200,
            log_interval=300,
            eval_interval=0,
            eval_episodes=1,
            checkpoint_interval=0,
            runs_dir=str(tmp_path),
            run_name="ltd3",
            progress_bar=False,
            tensorboard=False,
            max_episode_steps=100,
            buffer_capacity=2000,
        ),
    )
    result = trainer.train()
    assert result.updates == 100
    progress = (tmp_path / "ltd3" / "progress.csv").read_text()
    assert "train/lyapunov_lie_derivative" in progress and "train/actor_lyapunov" in progress
    stored = trainer.buffer.sample(64, np.random.default_rng(0))
    learned = trainer.learner
    assert isinstance(learned, LyapunovTD3)
    assert np.isfinite(learned.value(stored.obs, stored.goal)).all()
