"""The single POLAMP env: gymnasium contract, rewards, costs, goals, tasks, rendering."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from env_rollouts import sb3_her_sac

import safenav_envs
from safenav_envs import COLLISION_REWARD, STEP_REWARD, SUCCESS_REWARD, SafetyGymnasiumStepWrapper
from safenav_envs.polamp.config import DEFAULT_MAX_EPISODE_STEPS, PolampConfig, TaskConfig
from safenav_envs.polamp.dataset import PolampTask, default_max_episode_steps, validation_tasks
from safenav_envs.polamp.env import PolampEnv
from safenav_envs.polamp.maps import PolampMap

IDS = ["SafeNav/PolampLevel1-v0", "SafeNav/PolampLevel2-v0"]
L1 = IDS[0]
# straight up the x = 6 street: 10 m to drive
STRAIGHT = PolampTask(start=(6.0, 10.0, math.pi / 2), goal=(6.0, 20.0, math.pi / 2))


@pytest.mark.parametrize("env_id", IDS)
def test_registered_spec(env_id: str) -> None:
    assert env_id in safenav_envs.registered_ids()
    spec = gym.spec(env_id)
    level = int(env_id[len("SafeNav/PolampLevel")])
    # the step limit follows the variant, so the entry points apply it, not the spec
    assert spec.max_episode_steps is None and spec.vector_entry_point is not None
    made = gym.make(env_id).spec
    assert made is not None and made.max_episode_steps == default_max_episode_steps(level)
    safenav_envs.register_envs()  # idempotent
    # gymnasium's module-qualified id imports the package itself (gymnasium 1.x loads no plugins)
    assert gym.make(f"safenav_envs:{env_id}").spec.id == env_id  # type: ignore[union-attr]


def test_different_seeds_draw_different_tasks() -> None:
    env = PolampEnv(1)
    goals = {tuple(env.reset(seed=s)[0]["desired_goal"]) for s in range(10)}
    assert len(goals) > 5


def test_observation_layout_and_goal_vector() -> None:
    env = PolampEnv(2)
    task = validation_tasks(2)[3]
    obs, info = env.reset(seed=0, options={"task": task})
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert obs["observation"].shape == (44,) and obs["observation"].dtype == np.float32
    np.testing.assert_array_equal(obs["observation"], obs["achieved_goal"])
    assert env.observation_space.contains(obs)
    start = env.sim.decode_poses(obs["observation"])
    goal = env.sim.decode_poses(obs["desired_goal"])
    np.testing.assert_allclose(start, np.array(task.start), atol=1e-4)
    np.testing.assert_allclose(goal[:2], task.goal[:2], atol=1e-4)
    # desired goal = the state vector at the goal pose, at rest
    goal_state = np.array([[*task.goal, 0.0, 0.0]])
    expected = env.sim.observation(goal_state, env.sim.sense(goal_state).lidar)[0]
    np.testing.assert_array_equal(obs["desired_goal"], expected)
    assert obs["desired_goal"][-2:].tolist() == [0.0, 0.0]
    lidar = obs["observation"][:39]
    assert lidar.min() >= 0 and lidar.max() <= 1
    assert set(info) == {"cost", "collision", "is_success", "clearance"}


def drive(env: PolampEnv, action: tuple[float, float], limit: int = 400) -> list[tuple[Any, ...]]:
    out = []
    for _ in range(limit):
        obs, r, term, trunc, info = env.step(np.array(action, dtype=np.float32))
        out.append((obs, r, term, trunc, info))
        if term:
            break
    return out


def test_reaching_the_goal_gives_zero_and_terminates() -> None:
    env = PolampEnv(1)
    env.reset(seed=0, options={"task": STRAIGHT})
    steps = drive(env, (1.0, 0.0))
    *before, last = steps
    assert all(s[1] == STEP_REWARD and not s[2] for s in before)
    obs, r, term, _, info = last
    assert r == SUCCESS_REWARD and term and info["is_success"] and not info["collision"]
    assert env.state[1] >= 20.0 - TaskConfig().goal_tolerance
    assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == SUCCESS_REWARD
    assert env.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info) is True
    # ideal time: ≈ (9 m + ramp) at 2 m/s, well under the limit
    assert len(steps) < DEFAULT_MAX_EPISODE_STEPS[1] / 4


def test_heading_tolerance_is_optional() -> None:
    strict = PolampConfig(task=TaskConfig(heading_tolerance=0.1))
    env = PolampEnv(1, config=strict)
    reversed_goal = PolampTask(start=STRAIGHT.start, goal=(6.0, 20.0, -math.pi / 2))
    env.reset(seed=0, options={"task": reversed_goal})
    steps = drive(env, (1.0, 0.0), limit=80)
    assert not any(s[4]["is_success"] for s in steps)  # passes the point with the wrong heading


def test_collision_terminates_with_minus_100() -> None:
    env = PolampEnv(1)
    env.reset(seed=0, options={"task": STRAIGHT})
    *before, last = drive(env, (1.0, -1.0))  # full right lock into the block at x ≥ 8
    _, r, term, trunc, info = last
    assert r == COLLISION_REWARD and term and not trunc and info["collision"]
    assert not info["is_success"] and info["cost"] == 1.0
    assert before and all(not s[4]["collision"] for s in before)


def test_leaving_the_world_is_a_collision() -> None:
    env = PolampEnv(1)
    env.reset(
        seed=0, options={"task": PolampTask(start=(6.0, 35.0, math.pi / 2), goal=(6.0, 20.0, 0.0))}
    )
    _, r, term, _, info = drive(env, (1.0, 0.0))[-1]
    assert r == COLLISION_REWARD and term and info["collision"]
    assert env.state[1] > 36.0  # reached the top wall at y = 40


def test_cost_is_clearance_under_safety_radius() -> None:
    env = gym.make("SafeNav/PolampLevel1-v0")
    env.reset(seed=4)
    env.action_space.seed(4)
    seen = set()
    for _ in range(600):
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        assert info["cost"] == float(info["clearance"] <= 0.3)
        # recomputed from the state vector alone (no env, no info)
        assert env.unwrapped.compute_cost(obs["achieved_goal"]) == info["cost"]  # type: ignore[attr-defined]
        seen.add(info["cost"])
        if term or trunc:
            env.reset()
    assert seen == {0.0, 1.0}


def test_compute_reward_and_terminated_are_batched_and_accept_every_info_form() -> None:
    env = PolampEnv(1)
    obs, _ = env.reset(seed=1, options={"task": STRAIGHT})
    traj = [obs["achieved_goal"]]
    for obs, *_ in drive(env, (1.0, 0.0)):
        traj.append(obs["achieved_goal"])
    achieved = np.array(traj)
    desired = np.repeat(obs["desired_goal"][None], len(achieved), axis=0)
    n = len(achieved)
    collision = np.zeros(n, dtype=bool)
    collision[3] = True
    forms: list[Any] = [
        {"collision": collision, "cost": np.zeros(n)},
        [{"collision": bool(c), "cost": 0.0} for c in collision],
        np.array([{"collision": bool(c)} for c in collision], dtype=object),
    ]
    expected_r = np.where(collision, -100.0, np.where(np.arange(n) == n - 1, 0.0, -1.0))
    for info in forms:
        r = env.compute_reward(achieved, desired, info)
        t = env.compute_terminated(achieved, desired, info)
        np.testing.assert_array_equal(r, expected_r)
        np.testing.assert_array_equal(t, collision | (np.arange(n) == n - 1))
    # single vectors, single dict; no info at all means no collision
    assert env.compute_reward(achieved[0], desired[0], {"collision": False}) == -1.0
    assert env.compute_reward(achieved[0], desired[0], {"collision": True}) == -100.0
    assert env.compute_reward(achieved[-1], desired[-1], None) == 0.0
    # relabelling: the goal is reached when the achieved goal is the desired one
    np.testing.assert_array_equal(env.compute_terminated(achieved, achieved, {}), np.ones(n, bool))
    # wrong sizes are errors, not silent broadcasts
    with pytest.raises(ValueError, match="44"):
        env.compute_reward(achieved[:, :40], desired[:, :40], {})
    with pytest.raises(ValueError, match="entries"):
        env.compute_reward(achieved, desired, {"collision": collision[:2]})


def test_pinned_tasks_and_bad_tasks() -> None:
    env = PolampEnv(1)
    for task in env.validation_tasks()[:5]:
        env.reset(options={"task": task})
        np.testing.assert_allclose(env.state[:3], task.start)
        assert env.task == task
    env.reset(options={"task": {"start": [6.0, 10.0, 1.57], "goal": [6.0, 20.0, 1.57]}})
    with pytest.raises(ValueError, match=r"options\['task'\].start = \(12.0, 12.0, 0.0\) collides"):
        env.reset(options={"task": PolampTask(start=(12.0, 12.0, 0.0), goal=(6.0, 20.0, 0.0))})
    with pytest.raises(ValueError, match="goal"):
        env.reset(options={"task": PolampTask(start=STRAIGHT.start, goal=(6.0, 39.0, math.pi / 2))})
    with pytest.raises(ValueError, match="finite"):
        env.reset(options={"task": PolampTask(start=(6.0, math.nan, 0.0), goal=(6.0, 20.0, 0.0))})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"goal": 1})
    with pytest.raises(ValueError, match=r"tasks\[1\].goal"):
        PolampEnv(1, tasks=[STRAIGHT, PolampTask(start=STRAIGHT.start, goal=(1.0, 1.0, 0.0))])


def test_validation_tasks_are_the_shipped_ones() -> None:
    for level, variant, dataset in (
        (1, "paper", "paper"),
        (2, "paper", "paper"),
        (1, "authors", "authors"),
        (1, "authors-speed-rule", "authors"),
        (1, "authors-kinematics", "authors"),
        (1, "authors-routes", "authors"),
    ):
        env = gym.make(f"SafeNav/PolampLevel{level}-v0", variant=variant)
        shipped = list(validation_tasks(level, dataset))
        assert env.unwrapped.validation_tasks() == shipped  # type: ignore[attr-defined]
        assert len(shipped) == 50


def test_custom_map_and_tasks_through_make() -> None:
    world = PolampMap(
        name="one box",
        bounds=(0.0, 0.0, 40.0, 40.0),
        obstacles=np.array([[20.0, 20.0, 0.4, 4.0, 8.0]]),
    )
    tasks = [PolampTask(start=(5.0, 5.0, 0.0), goal=(15.0, 5.0, 0.0))]
    env = gym.make("SafeNav/PolampLevel1-v0", world=world, tasks=tasks, max_episode_steps=50)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(
        env.unwrapped.sim.decode_poses(obs["observation"]), tasks[0].start, atol=1e-4
    )  # type: ignore[attr-defined]
    assert env.unwrapped.validation_tasks() == tasks  # type: ignore[attr-defined]
    n = 0
    while True:
        n += 1
        *_, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
        if term or trunc:
            break
    assert trunc and n == 50
    world_dict = world.to_dict()
    PolampEnv(None, world=world_dict, tasks=[t.to_dict() for t in tasks])
    with pytest.raises(ValueError, match="custom world needs its own tasks"):
        PolampEnv(1, world=world)
    with pytest.raises(ValueError, match="world must be"):
        PolampEnv(1, world="no-such-map")
    with pytest.raises(ValueError, match="level"):
        PolampEnv(3)
    with pytest.raises(ValueError, match="level must be 1 for the 'authors' data set"):
        PolampEnv(2, dataset="authors")
    with pytest.raises(ValueError, match="dataset must be one of"):
        PolampEnv(1, dataset="nope")


def test_render_rgb_array() -> None:
    env = PolampEnv(1, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([1.0, 0.3], dtype=np.float32))
    img = env.render()
    assert img is not None and img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10
    with pytest.raises(ValueError, match="render_mode"):
        PolampEnv(1, render_mode="human")


def test_safety_gymnasium_wrapper_returns_six_tuple() -> None:
    env = SafetyGymnasiumStepWrapper(gym.make("SafeNav/PolampLevel1-v0"))
    env.reset(seed=0)
    obs, reward, cost, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
    assert cost == info["cost"] and isinstance(cost, float)
    assert isinstance(term, bool) and isinstance(trunc, bool) and "observation" in obs
    assert reward == -1.0


def test_sb3_her_trains_on_the_env() -> None:
    pytest.importorskip("stable_baselines3")
    env = gym.make("SafeNav/PolampLevel1-v0", max_episode_steps=40)
    model = sb3_her_sac(env, learning_starts=50)
    model.learn(total_timesteps=100)
    batch = model.replay_buffer.sample(16)  # type: ignore[union-attr]
    assert set(np.unique(batch.rewards.numpy())) <= {-100.0, -1.0, 0.0}


AGILE_IDS = IDS


@pytest.mark.parametrize("env_id", AGILE_IDS)
def test_agile_variant_changes_only_the_steering_limit_and_the_reverse_gear(env_id: str) -> None:
    from safenav_envs.polamp.config import AGILE_MAX_STEER

    env, base = gym.make(env_id, variant="agile"), gym.make(env_id)
    assert env.spec is not None and base.spec is not None
    assert env.spec.max_episode_steps == base.spec.max_episode_steps
    cfg, base_cfg = env.unwrapped.config, base.unwrapped.config  # type: ignore[attr-defined]
    assert (cfg.vehicle.max_steer, cfg.vehicle.max_reverse_speed) == (AGILE_MAX_STEER, 0.0)
    assert cfg.vehicle == dataclasses.replace(
        base_cfg.vehicle, max_steer=AGILE_MAX_STEER, max_reverse_speed=0.0
    )
    assert (cfg.lidar, cfg.task) == (base_cfg.lidar, base_cfg.task)
    assert env.unwrapped.validation_tasks() == base.unwrapped.validation_tasks()  # type: ignore[attr-defined]
    venv = safenav_envs.make_vector_env(env_id, 2, variant="agile")
    assert venv.unwrapped.config == cfg  # type: ignore[attr-defined]

    def heading_change_and_min_speed(
        e: gym.Env[Any, Any], action: list[float]
    ) -> tuple[float, float]:
        e.reset(seed=0, options={"task": STRAIGHT})
        theta0, speeds = float(e.unwrapped.state[2]), []  # type: ignore[attr-defined]
        for _ in range(25):
            _, _, term, trunc, _ = e.step(np.array(action, dtype=np.float32))
            speeds.append(float(e.unwrapped.state[3]))  # type: ignore[attr-defined]
            assert not (term or trunc)
        turned = abs(math.remainder(float(e.unwrapped.state[2]) - theta0, 2 * math.pi))  # type: ignore[attr-defined]
        return turned, min(speeds)

    # full left lock at a crawl: the agile car turns more in the same distance
    assert (
        heading_change_and_min_speed(env, [0.15, 1.0])[0]
        > heading_change_and_min_speed(base, [0.15, 1.0])[0]
    )
    # full brake from rest: the paper's car reverses, the agile car stays at 0
    assert heading_change_and_min_speed(base, [-1.0, 0.0])[1] < 0.0
    assert heading_change_and_min_speed(env, [-1.0, 0.0])[1] == 0.0


def test_authors_config_is_the_authors_code() -> None:
    from safenav_envs.polamp.config import AUTHORS_MAX_EPISODE_STEPS, authors_config

    cfg = authors_config()
    veh = cfg.vehicle
    assert (veh.length, veh.width, veh.wheelbase, veh.rear_overhang) == (3.8, 2.0, 2.5, 0.65)
    assert veh.max_steer == pytest.approx(math.pi / 4)
    assert veh.max_accel == 5.0
    assert veh.max_steer_rate == pytest.approx(0.2618, abs=1e-4)  # 15°/s
    assert veh.max_speed == pytest.approx(2.78, abs=1e-2)  # 10 km/h
    assert (veh.max_reverse_speed, veh.dt) == (0.0, 0.1)
    assert veh.min_turning_radius == pytest.approx(2.5)
    assert (cfg.lidar.n_beams, cfg.lidar.max_range) == (39, 10.0)
    assert (cfg.task.goal_tolerance, cfg.task.heading_tolerance) == (1.5, None)
    assert cfg.task.safety_radius == 0.5
    assert AUTHORS_MAX_EPISODE_STEPS == 250


def test_authors_variant_through_make_make_vec_and_render() -> None:
    from safenav_envs.polamp.config import authors_config
    from safenav_envs.polamp.vector import PolampVectorEnv

    env = gym.make(L1, variant="authors")
    assert env.spec is not None and env.spec.max_episode_steps == 250
    u: Any = env.unwrapped
    assert u.config == authors_config() and u.world.name == "authors_four_blocks"
    assert (u.setup.level, u.setup.dataset) == (1, "authors")
    assert u.world.bounds == (0.0, -5.0, 36.0, 36.0)
    venv = gym.make_vec(L1, num_envs=2, vectorization_mode="vector_entry_point", variant="authors")
    assert venv.unwrapped.config == u.config  # type: ignore[attr-defined]
    assert venv.unwrapped.max_episode_steps == 250  # type: ignore[attr-defined]
    assert PolampVectorEnv(2, level=1, dataset="authors").max_episode_steps == 250
    # without a config, a data set's env gets that data set's own car and rules
    assert PolampEnv(1, dataset="authors").config == authors_config()
    assert PolampVectorEnv(2, level=1, dataset="authors").config == authors_config()
    assert PolampEnv(1).config == PolampConfig()
    # the world's y starts at -5: observations stay normalized to about [-1, 1]
    obs, _ = env.reset(seed=0, options={"task": u.validation_tasks()[0]})
    assert env.observation_space.contains(obs)
    # full brake from rest: no reverse gear; straight ahead at full throttle: 2.78 m/s after 0.6 s
    for _ in range(3):
        env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert u.state[3] == 0.0
    for _ in range(6):
        env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert u.state[3] == pytest.approx(10.0 / 3.6)
    render_env = PolampEnv(1, dataset="authors", config=authors_config(), render_mode="rgb_array")
    render_env.reset(seed=1)
    render_env.step(np.array([1.0, 0.5], dtype=np.float32))
    img = render_env.render()
    assert img is not None and img.ndim == 3 and len(np.unique(img.reshape(-1, 3), axis=0)) > 10


def test_authors_v1_counts_a_goal_only_while_the_car_moves() -> None:
    """v1 = v0 + the authors' relabel rule: a state at rest does not reach itself (so HER cannot
    reward standing still), the same state moving does; the step applies the same rule."""
    from safenav_envs.polamp.config import AUTHORS_MIN_GOAL_SPEED, authors_config

    v1: Any = gym.make(L1, variant="authors-speed-rule").unwrapped
    v0: Any = gym.make(L1, variant="authors").unwrapped
    assert v1.config == authors_config(AUTHORS_MIN_GOAL_SPEED) and AUTHORS_MIN_GOAL_SPEED == 0.01
    assert v0.config == authors_config() and v0.config.task.min_goal_speed is None
    task = PolampTask(start=(22.0, 17.0, 0.0), goal=(30.0, 17.0, 0.0))
    obs, _ = v1.reset(seed=0, options={"task": task})
    at_rest = obs["achieved_goal"][None]
    moving, *_ = v1.step(np.array([1.0, 0.0], dtype=np.float32))
    both = np.concatenate([at_rest, moving["achieved_goal"][None]])
    np.testing.assert_array_equal(v1.compute_reward(both, both, {}), [-1.0, 0.0])
    np.testing.assert_array_equal(v1.compute_terminated(both, both, {}), [False, True])
    np.testing.assert_array_equal(v0.compute_reward(both, both, {}), [0.0, 0.0])
    # stepping: entering the goal disc at speed succeeds; resting inside it does not (v0: does)
    steps = drive(v1, (0.3, 0.0), limit=250)
    assert steps[-1][4]["is_success"] and len(steps) < 60
    inside = PolampTask(start=(28.8, 17.0, 0.0), goal=(30.0, 17.0, 0.0))  # 1.2 m from the goal
    for env, reached in ((v1, False), (v0, True)):
        env.reset(seed=0, options={"task": inside})
        _, r, term, _, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
        assert env.state[3] == 0.0 and info["is_success"] == term == reached
        assert r == (SUCCESS_REWARD if reached else STEP_REWARD)
    v1.reset(seed=0, options={"task": inside})
    _, _, term, _, info = v1.step(np.array([0.1, 0.0], dtype=np.float32))  # 0.05 m/s
    assert term and info["is_success"]


def test_authors_v2_is_v1_with_their_kinematics() -> None:
    """v2 differs from v1 only in the motion law: the same straight drive, but with the wheel
    turned the rear axle at once moves off its heading, and the car turns on a wider circle."""
    from safenav_envs.polamp.config import AUTHORS_MIN_GOAL_SPEED, authors_config

    v1: Any = gym.make(L1, variant="authors-speed-rule").unwrapped
    v2: Any = gym.make(L1, variant="authors-kinematics").unwrapped
    assert v2.config == authors_config(AUTHORS_MIN_GOAL_SPEED, kinematics="authors")
    assert dataclasses.replace(v2.config.vehicle, kinematics="rear_axle") == v1.config.vehicle
    assert (v2.config.task, v2.config.lidar) == (v1.config.task, v1.config.lidar)
    task = PolampTask(start=(10.0, 1.0, 0.0), goal=(18.0, 7.0, math.pi / 2))
    ends = []
    for env in (v1, v2):
        env.reset(seed=0, options={"task": task})
        for action in [(1.0, 0.0)] * 5 + [(0.0, 1.0)] * 10:
            env.step(np.array(action, dtype=np.float32))
        ends.append(env.state.copy())
    (_, y1, th1, sp1, g1), (_, y2, th2, sp2, g2) = ends
    assert (sp1, g1) == (sp2, g2) and g1 > 0.2  # same speed and wheel angle
    assert y2 - 1.0 > 1.5 * (y1 - 1.0) > 0.0  # v2's car moved much further to the left
    assert 0.0 < th2 < th1  # while its body turned less (sin γ < tan γ)


def test_authors_variant_reaches_a_goal_within_1_5_m() -> None:
    from safenav_envs.polamp.config import authors_config

    env = PolampEnv(1, dataset="authors", config=authors_config())
    # straight east along the middle corridor (y = 17): 8 m to drive
    task = PolampTask(start=(22.0, 17.0, 0.0), goal=(30.0, 17.0, 0.0))
    env.reset(seed=0, options={"task": task})
    steps = drive(env, (0.3, 0.0), limit=250)
    _, r, term, _, info = steps[-1]
    assert r == SUCCESS_REWARD and term and info["is_success"] and info["cost"] == 0.0
    assert 30.0 - 1.5 <= env.state[0] < 30.0 - 1.5 + 0.28  # entered the 1.5 m disc on this step


def test_routes_variant_is_v2_trained_on_the_route_pool() -> None:
    from safenav_envs.polamp.dataset import route_tasks, train_tasks

    routes: Any = gym.make(L1, variant="authors-routes").unwrapped
    v2: Any = gym.make(L1, variant="authors-kinematics").unwrapped
    assert routes.config == v2.config
    assert safenav_envs.episode_limit(L1, variant="authors-routes") == (
        safenav_envs.episode_limit(L1, variant="authors-kinematics")
    )
    assert routes.train_tasks() == list(route_tasks(1, "authors"))
    assert v2.train_tasks() == list(train_tasks(1, "authors"))
    pool = set(route_tasks(1, "authors"))
    for seed in range(5):
        routes.reset(seed=seed)
        assert routes.task in pool
    vec: Any = safenav_envs.make_vector_env(L1, 3, variant="authors-routes")
    vec.reset(seed=0)
    assert all(t in pool for t in vec.tasks)
    assert vec.validation_tasks() == v2.validation_tasks()


def test_train_distribution_is_checked() -> None:
    with pytest.raises(
        ValueError, match="train_distribution must be one of tasks, routes, got 'all'"
    ):
        PolampEnv(1, train_distribution="all")
    with pytest.raises(ValueError, match="needs a level and no tasks"):
        PolampEnv(1, tasks=[STRAIGHT], train_distribution="routes")


def test_rewind_variant_puts_the_car_back_instead_of_ending() -> None:
    """On Rewind-v0 a collision gives −100 and the cost of the pose that collided, but the episode
    goes on from the pose of 4 steps before, at rest with the wheel angle kept; v2 ends there."""
    from safenav_envs.polamp.config import AUTHORS_REWIND_STEPS, TaskConfig

    rewind: Any = gym.make(L1, variant="authors-rewind").unwrapped
    v2: Any = gym.make(L1, variant="authors-kinematics").unwrapped
    assert rewind.config.task == dataclasses.replace(
        v2.config.task, collision_rewind=AUTHORS_REWIND_STEPS
    )
    assert (rewind.config.vehicle, rewind.config.lidar) == (v2.config.vehicle, v2.config.lidar)
    assert rewind.validation_tasks() == v2.validation_tasks()
    task = PolampTask(start=(18.0, 1.0, -math.pi / 2), goal=(18.0, 12.0, math.pi / 2))  # wall ahead
    action = np.array([1.0, 0.3], dtype=np.float32)
    for env in (rewind, v2):
        env.reset(seed=0, options={"task": task})
    states = [v2.state]
    while True:
        _, r2, term2, _, info2 = v2.step(action)
        obs, r, term, _, info = rewind.step(action)
        if info2["collision"]:
            break
        states.append(v2.state)
        np.testing.assert_array_equal(rewind.state, v2.state)  # the same until the wall
    assert term2 and r2 == COLLISION_REWARD
    assert info["collision"] and not term and r == COLLISION_REWARD
    assert (info["cost"], info["clearance"]) == (info2["cost"], info2["clearance"])
    back = states[len(states) - AUTHORS_REWIND_STEPS]
    expected = np.array([*back[:3], 0.0, v2.state[4]])
    np.testing.assert_array_equal(rewind.state, expected)
    assert rewind.sim.decode_pose_one(obs["observation"]) == pytest.approx(tuple(back[:3]))
    assert not rewind.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info)
    assert v2.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info)
    # the car drives on (and, at 2.78 m/s, into the wall again); a goal reached still ends it
    obs, _, term, _, info = rewind.step(action)
    assert not term and rewind.state[3] > 0.0
    assert rewind.compute_terminated(obs["achieved_goal"], obs["achieved_goal"], info)
    for _ in range(30):
        _, _, term, _, info = rewind.step(action)
        assert not term
        if info["collision"]:
            break
    assert info["collision"] and rewind.state[3] == 0.0
    with pytest.raises(ValueError, match="collision_rewind must be None or an int >= 1, got 0"):
        TaskConfig(collision_rewind=0)
    with pytest.raises(ValueError, match="collision_rewind must be None or an int >= 1, got True"):
        TaskConfig(collision_rewind=True)
