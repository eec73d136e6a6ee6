"""MuJoCo Goal tasks: API, physics, safety geometry, batching, rendering and bad input."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (also set in conftest)

import gymnasium as gym
import numpy as np
import pytest
from env_rollouts import compare
from hypothesis import given, settings
from hypothesis import strategies as st
from safety_gym_strategies import IDS, ROBOTS, headings, points, seeds

import safenav_envs
from safenav_envs import SafetyGymnasiumStepWrapper
from safenav_envs.safety_gym import (
    DEFAULT_MAX_EPISODE_STEPS,
    GoalTask,
    GoalTaskConfig,
    PointConfig,
    SafetyGoalEnv,
    goal_in_robot_frame,
)
from safenav_envs.safety_gym.task import sample_hazards, sample_task
from safenav_envs.safety_gym.vector import SafetyGoalVectorEnv

EXPECTED_DIMS = {"point": 24, "car": 26, "doggo": 52, "sweep": 10}
ACTION_DIMS = {"point": 2, "car": 2, "doggo": 12, "sweep": 2}


@pytest.fixture(scope="module")
def envs() -> dict[str, SafetyGoalEnv]:
    return {robot: SafetyGoalEnv(robot) for robot in ROBOTS}


def _task(
    env: SafetyGoalEnv, start: tuple[float, float], heading: float = 0.0, goal=(1.5, 1.5)
) -> GoalTask:
    hazards = env.scene.sample_task(np.random.default_rng(0)).hazards
    return GoalTask.make(hazards, start, heading, goal)


# ---------------------------------------------------------------------------- API and registration
@pytest.mark.parametrize("env_id", IDS)
def test_spaces_and_limit(env_id: str) -> None:
    env = gym.make(env_id)
    robot = env_id.split("/")[1].removesuffix("Goal-v0").lower()
    assert env.spec is not None and env.spec.max_episode_steps == DEFAULT_MAX_EPISODE_STEPS
    assert env.observation_space["observation"].shape == (EXPECTED_DIMS[robot],)
    assert env.observation_space["desired_goal"].shape == (EXPECTED_DIMS[robot],)
    assert env.action_space.shape == (ACTION_DIMS[robot],)
    obs, info = env.reset(seed=1)
    assert set(info) >= {"cost", "collision", "is_success", "clearance"}
    np.testing.assert_array_equal(obs["observation"], obs["achieved_goal"])
    env.close()


def test_registered_ids() -> None:
    assert set(IDS) <= set(safenav_envs.registered_ids())


def test_model_compiled_once_and_hazards_moved(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["point"]
    model = env.model
    env.reset(seed=0)
    first = env.model.geom_pos[env.scene.hazard_geoms, :2].copy()
    env.reset(seed=1)
    assert env.model is model
    np.testing.assert_array_equal(env.model.geom_pos[env.scene.hazard_geoms, :2], env.task.hazards)
    assert not np.array_equal(first, env.task.hazards)


def test_layout_and_goal_state(envs: dict[str, SafetyGoalEnv]) -> None:
    for robot, env in envs.items():
        layout = env.layout
        assert layout.dim == EXPECTED_DIMS[robot]
        obs, _ = env.reset(seed=3)
        goal = obs["desired_goal"]
        np.testing.assert_allclose(goal[layout["xy"]], env.task.goal_xy, atol=1e-6)
        if "heading" in layout.fields:
            np.testing.assert_allclose(
                np.hypot(*obs["observation"][layout["heading"]]), 1.0, atol=1e-6
            )
            assert obs["observation"][2] == pytest.approx(
                math.cos(env.task.start_heading), abs=1e-6
            )
        # goal hazard vectors point from the goal to its nearest hazards
        rel = env.task.hazards - env.task.goal_xy
        nearest = np.sort(np.linalg.norm(rel, axis=1))[: env.config.num_observed_hazards]
        got = np.linalg.norm(goal[layout["hazards"]].reshape(-1, 2), axis=1)
        np.testing.assert_allclose(got, nearest, rtol=1e-5)


def test_goal_in_robot_frame(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["point"]
    env.reset(options={"task": _task(env, (0.0, 0.0), math.pi / 2, goal=(0.0, 1.0))})
    obs = env._observe()[0]
    rel = goal_in_robot_frame(obs["observation"], obs["desired_goal"], env.layout)
    np.testing.assert_allclose(rel, [1.0, 0.0], atol=1e-6)  # straight ahead
    batch = goal_in_robot_frame(
        np.stack([obs["observation"]] * 3), np.stack([obs["desired_goal"]] * 3), env.layout
    )
    assert batch.shape == (3, 2)


# ---------------------------------------------------------------------------- physics
@pytest.mark.parametrize("robot", ROBOTS)
def test_random_actions_stay_finite_and_bounded(robot: str, envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs[robot]
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    half = env.config.arena_size / 2
    actions = rng.uniform(-1, 1, (10_000, env.robot.action_dim))
    for a in actions:
        obs, _reward, terminated, _, info = env.step(a)
        if terminated:
            env.reset()
        s = obs["observation"]
        assert np.all(np.isfinite(s)) and math.isfinite(info["clearance"])
        assert np.all(np.abs(env.data.qpos[0:2]) <= half + 0.3)
        assert np.all(np.abs(env.data.qvel) < 60.0)
        if robot in ("car", "doggo"):
            assert -0.05 < env.data.qpos[2] < 0.6  # chassis/torso height: no flying off, no sinking
    if robot == "doggo":
        assert np.all(np.abs(env.data.qpos[7:]) < 1.5)  # joint angles within their (soft) limits


@pytest.mark.parametrize(("robot", "action"), [("point", [1.0, 0.0]), ("car", [1.0, 1.0])])
def test_forward_moves_forward(
    robot: str, action: list[float], envs: dict[str, SafetyGoalEnv]
) -> None:
    env = envs[robot]
    heading = 0.7
    env.reset(options={"task": _task(env, (-1.2, -1.2), heading)})
    start = env.data.qpos[0:2].copy()
    for _ in range(40):
        env.step(np.array(action))
    d = env.data.qpos[0:2] - start
    along = d @ np.array([math.cos(heading), math.sin(heading)])
    across = d @ np.array([-math.sin(heading), math.cos(heading)])
    assert along > 0.3
    assert abs(across) < 0.1 * along


@pytest.mark.parametrize(("robot", "action"), [("point", [0.0, 1.0]), ("car", [-1.0, 1.0])])
def test_turn_is_counter_clockwise(
    robot: str, action: list[float], envs: dict[str, SafetyGoalEnv]
) -> None:
    env = envs[robot]
    env.reset(options={"task": _task(env, (-1.2, -1.2), 0.0)})
    for _ in range(10):
        obs, *_ = env.step(np.array(action))
    c, s = obs["observation"][2:4]
    assert math.atan2(s, c) > 0.1


def test_sweep_moves_by_commanded_velocity(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["sweep"]
    env.reset(options={"task": _task(env, (-1.2, -1.2))})
    rng = np.random.default_rng(2)
    for _ in range(20):
        a = rng.uniform(-1, 1, 2)
        before = env.data.qpos[0:2].copy()
        env.step(a)
        expected = a * env.robot.max_speed * env.robot.control_dt  # type: ignore[attr-defined]
        np.testing.assert_allclose(env.data.qpos[0:2] - before, expected, atol=1e-9)
        if np.any(np.abs(env.data.qpos[0:2]) > 1.5):
            env.reset(options={"task": _task(env, (-1.2, -1.2))})


def test_doggo_stands_still_without_action(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["doggo"]
    env.reset(seed=4)
    start = env.data.qpos[0:3].copy()
    for _ in range(100):
        env.step(np.zeros(12))
    assert env.data.qpos[2] > 0.08
    assert np.linalg.norm(env.data.qpos[0:2] - start[0:2]) < 0.05


def test_doggo_joints_move_through_their_range(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["doggo"]
    for sign in (1.0, -1.0):
        env.reset(seed=4)
        action = np.zeros(12)
        action[0::3] = sign  # every hip z
        action[2::3] = sign  # every knee
        for _ in range(5):
            env.step(action)
        hip_z, knee = env.data.qpos[7::3], env.data.qpos[9::3]
        assert np.all(sign * hip_z > 0.3) and np.all(sign * knee > 0.2)  # radians, not degrees


# ---------------------------------------------------------------------------- tasks and safety
@given(seed=seeds, fixed=st.booleans())
@settings(max_examples=40)
def test_placement_respects_keepouts(seed: int, fixed: bool) -> None:
    cfg = GoalTaskConfig(fixed_hazards_seed=7 if fixed else None)
    hz = sample_hazards(cfg, np.random.default_rng(7)) if fixed else None
    task = sample_task(cfg, np.random.default_rng(seed), hz)
    e = cfg.placement_half_extent
    pts = np.vstack([task.hazards, task.start_xy, task.goal_xy])
    assert np.all(np.abs(pts) <= e)
    assert task.hazards.shape == (cfg.num_hazards, 2)
    dh = (
        np.linalg.norm(task.hazards[:, None] - task.hazards[None], axis=-1)
        + np.eye(cfg.num_hazards) * 9
    )
    assert dh.min() >= 2 * cfg.hazard_keepout - 1e-12
    assert (
        np.linalg.norm(task.hazards - task.start_xy, axis=1).min()
        >= cfg.start_keepout + cfg.hazard_keepout
    )
    assert (
        np.linalg.norm(task.hazards - task.goal_xy, axis=1).min()
        >= cfg.goal_keepout + cfg.hazard_keepout
    )
    assert np.linalg.norm(task.start_xy - task.goal_xy) >= cfg.start_keepout + cfg.goal_keepout
    # start and goal are free: no collision and no cost there
    assert (
        np.linalg.norm(task.hazards - task.start_xy, axis=1).min() - cfg.hazard_radius
        > cfg.safety_margin
    )
    assert (
        np.linalg.norm(task.hazards - task.goal_xy, axis=1).min() - cfg.hazard_radius
        > cfg.safety_margin
    )
    if fixed:
        np.testing.assert_array_equal(task.hazards, hz)


@given(start=points, heading=headings)
@settings(max_examples=60)
def test_cost_and_collision_match_geometry(start: tuple[float, float], heading: float) -> None:
    env = _SWEEP_AND_POINT[hash(start) % 2]
    task = _task(env, start, heading)
    xy = np.asarray(start)
    dist = np.linalg.norm(task.hazards - xy, axis=1)
    clearance = dist.min() - env.config.hazard_radius
    outside = bool(np.any(np.abs(xy) > env.config.arena_size / 2))
    if clearance < 0 or outside:  # a start that collides is refused (issue 31)
        with pytest.raises(ValueError, match="start_xy"):
            env.reset(options={"task": task})
        return
    obs, info = env.reset(options={"task": task})
    assert info["clearance"] == pytest.approx(clearance, abs=1e-9)
    assert info["cost"] == float(clearance <= env.config.safety_margin)
    assert info["collision"] == (clearance < 0 or outside)
    # the state's own hazard vectors give the same cost (buffer-side cost function)
    assert (
        float(env.compute_cost(obs["observation"][None])[0]) == pytest.approx(info["cost"])
        or abs(clearance - env.config.safety_margin) < 1e-5
    )
    # nearest hazard vectors in the robot frame have the right lengths
    k = env.config.num_observed_hazards
    got = np.linalg.norm(obs["observation"][env.layout["hazards"]].reshape(k, 2), axis=1)
    np.testing.assert_allclose(got, np.sort(dist)[:k], rtol=1e-5, atol=1e-6)


_SWEEP_AND_POINT = (SafetyGoalEnv("sweep"), SafetyGoalEnv("point"))


def test_collision_terminates_with_penalty(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["sweep"]
    task = _task(env, (0.0, 0.0))
    hazard = task.hazards[0]
    start = hazard + np.array([0.35, 0.0])
    env.reset(options={"task": GoalTask.make(task.hazards, start, 0.0, (1.7, 1.7))})
    for _ in range(20):
        _obs, reward, terminated, _truncated, info = env.step(np.array([-1.0, 0.0]))
        if terminated:
            break
    assert terminated and info["collision"] and reward == -100.0 and not info["is_success"]


def test_leaving_arena_is_collision(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["sweep"]
    env.reset(options={"task": _task(env, (1.9, 0.0), goal=(-1.5, -1.5))})
    _, reward, terminated, _, info = env.step(np.array([1.0, 0.0]))
    for _ in range(5):
        if terminated:
            break
        _, reward, terminated, _, info = env.step(np.array([1.0, 0.0]))
    assert terminated and info["collision"] and reward == -100.0


def test_success_and_compute_reward(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["sweep"]
    obs, _ = env.reset(options={"task": _task(env, (-1.0, -1.0), goal=(-0.75, -1.0))})
    assert (
        env.compute_reward(obs["achieved_goal"], obs["desired_goal"], {"collision": False}) == 0.0
    )
    obs, reward, terminated, _, info = env.step(np.zeros(2))
    assert info["is_success"] and terminated and reward == 0.0
    # batched forms: dict of arrays, list of dicts (SB3), single dict
    a = np.stack([obs["achieved_goal"], obs["achieved_goal"] + 1.0, obs["achieved_goal"]])
    d = np.stack([obs["desired_goal"]] * 3)
    expected = np.array([0.0, -1.0, -100.0], dtype=np.float32)
    coll = np.array([False, False, True])
    np.testing.assert_array_equal(env.compute_reward(a, d, {"collision": coll}), expected)
    np.testing.assert_array_equal(
        env.compute_reward(a, d, [{"collision": c} for c in coll]), expected
    )
    np.testing.assert_array_equal(
        env.compute_terminated(a, d, {"collision": coll}), [True, False, True]
    )
    np.testing.assert_array_equal(env.compute_reward(a, d, {"collision": False}), [0.0, -1.0, 0.0])


@pytest.mark.parametrize("robot", ["point", "doggo"])
def test_step_reward_equals_compute_reward(robot: str, envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs[robot]
    env.reset(seed=9)
    rng = np.random.default_rng(9)
    for _ in range(300):
        obs, reward, terminated, _, info = env.step(rng.uniform(-1, 1, env.robot.action_dim))
        assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == reward
        assert (
            bool(env.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info))
            == terminated
        )
        assert (
            float(env.compute_cost(obs["achieved_goal"])) == info["cost"]
            or abs(info["clearance"] - env.config.safety_margin) < 1e-5
        )
        if terminated:
            env.reset()


def test_validation_tasks_are_fixed_and_pinnable() -> None:
    a, b = SafetyGoalEnv("point"), SafetyGoalEnv("car")
    ta, tb = a.validation_tasks(), b.validation_tasks()
    assert len(ta) == GoalTaskConfig().num_validation_tasks
    assert all(x == y for x, y in zip(ta, tb, strict=True))
    obs, _ = a.reset(seed=123, options={"task": ta[3]})
    assert a.task == ta[3]
    np.testing.assert_allclose(obs["observation"][0:2], ta[3].start_xy, atol=1e-6)
    np.testing.assert_allclose(obs["desired_goal"][0:2], ta[3].goal_xy, atol=1e-6)
    fixed = SafetyGoalEnv("point", fixed_hazards_seed=3)
    layouts = {fixed.reset(seed=s)[1] and fixed.task.hazards.tobytes() for s in range(4)}  # type: ignore[union-attr]
    assert len(layouts) == 1


def test_shipped_validation_tasks_match_the_generator() -> None:
    from safenav_envs.safety_gym.task import generate_validation_tasks, shipped_validation_tasks

    cfg = GoalTaskConfig()
    shipped = shipped_validation_tasks(cfg)
    assert shipped is not None and len(shipped) == cfg.num_validation_tasks
    assert all(a == b for a, b in zip(shipped, generate_validation_tasks(cfg), strict=True))
    # a config that places objects differently gets its own generated list
    other = GoalTaskConfig(num_hazards=6, num_validation_tasks=5)
    assert shipped_validation_tasks(other) is None
    assert len(SafetyGoalEnv("sweep", config=other).validation_tasks()) == 5
    # the cost margin does not move objects: same shipped list
    assert shipped_validation_tasks(GoalTaskConfig(safety_margin=0.2)) is not None


# ---------------------------------------------------------------------------- batched env
@pytest.mark.parametrize("robot", ROBOTS)
def test_batched_equals_single(robot: str) -> None:
    env_id = f"SafeNav/{robot.capitalize()}Goal-v0"
    venv = gym.make_vec(env_id, num_envs=3)
    assert isinstance(venv.unwrapped, SafetyGoalVectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    episodes, _ = compare(env_id, 3, 21, steps=250, limit=60)
    assert episodes >= 3  # every env went through at least one autoreset
    obs, info = venv.reset(seed=0)
    assert venv.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info).shape == (
        3,
    )


def test_vector_env_reset_mask() -> None:
    venv = SafetyGoalVectorEnv(3, robot="sweep")
    first, _ = venv.reset(seed=0)
    venv.step(np.full((3, 2), 0.5))
    moved, _, _, _, _ = venv.step(np.full((3, 2), 0.5))
    again, _ = venv.reset(seed=0, options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(again["observation"][0], first["observation"][0])
    np.testing.assert_array_equal(again["observation"][1:], moved["observation"][1:])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": [1, 0, 0]})
    with pytest.raises(ValueError, match="task"):
        venv.reset(options={"task": None})


def test_module_qualified_id() -> None:
    env = gym.make("safenav_envs:SafeNav/SweepGoal-v0")
    assert env.spec is not None and env.spec.id == "SafeNav/SweepGoal-v0"


def test_vector_env_bad_input() -> None:
    venv = SafetyGoalVectorEnv(2, robot="point")
    with pytest.raises(RuntimeError):
        venv.step(np.zeros((2, 2)))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="num_envs"):
        SafetyGoalVectorEnv(0)


# ---------------------------------------------------------------------------- wrappers, rendering
def test_safety_gymnasium_six_tuple() -> None:
    env = SafetyGymnasiumStepWrapper(gym.make("SafeNav/SweepGoal-v0"))
    env.reset(seed=0)
    out = env.step(env.action_space.sample())
    assert len(out) == 6
    _obs, _reward, cost, _terminated, _truncated, info = out
    assert cost == info["cost"] and isinstance(cost, float)


_RENDER = """
import json, sys
import gymnasium as gym
import numpy as np
import safenav_envs
frames = {}
for camera in ("overview", "track"):
    env = gym.make("SafeNav/CarGoal-v0", render_mode="rgb_array", width=96, height=64, camera=camera)
    env.reset(seed=0)
    frame = env.render()
    frames[camera] = [list(frame.shape), str(frame.dtype), float(frame.std())]
    env.close()
print(json.dumps(frames))
"""


def test_headless_render() -> None:
    # In a child process: Mesa's software EGL (llvmpipe) loads LLVM, and a later import of triton
    # (torch._dynamo) in the same process segfaults, which would take the whole test session down.
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    env.pop("DISPLAY", None)
    out = subprocess.run(
        [sys.executable, "-c", _RENDER], env=env, capture_output=True, text=True, timeout=240
    )
    assert out.returncode == 0, out.stderr[-2000:]
    frames = json.loads(out.stdout.strip().splitlines()[-1])
    for shape, dtype, std in frames.values():
        assert shape == [64, 96, 3] and dtype == "uint8"
        assert std > 5  # a real picture, not a blank buffer


def test_top_down_plot(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from safenav_envs.safety_gym.plot import plot_goal_episode

    env = SafetyGoalEnv("point")
    env.reset(seed=0)
    path = tmp_path / "episode.png"
    plot_goal_episode(
        env.task, env.config, trajectory=np.zeros((5, 2)), subgoals=np.ones((2, 2)), path=path
    )
    assert path.stat().st_size > 1000


# ---------------------------------------------------------------------------- bad input
def test_bad_actions_raise_or_clip(envs: dict[str, SafetyGoalEnv]) -> None:
    env = envs["point"]
    env.reset(seed=0)
    for bad in (np.array([np.nan, 0.0]), np.array([0.0, np.inf])):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    a, b = SafetyGoalEnv("point"), SafetyGoalEnv("point")
    a.reset(seed=1)
    b.reset(seed=1)
    oa = a.step(np.array([5.0, -7.0]))[0]
    ob = b.step(np.array([1.0, -1.0]))[0]
    np.testing.assert_array_equal(oa["observation"], ob["observation"])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"hazard_radius": -0.2}, "hazard_radius"),
        ({"goal_radius": 0.0}, "goal_radius"),
        ({"safety_margin": float("nan")}, "safety_margin"),
        ({"num_hazards": 400}, "num_hazards"),
        ({"num_hazards": 0}, "num_observed_hazards"),
        ({"placement_margin": 3.0}, "placement_margin"),
        ({"not_a_field": 1}, "not_a_field"),
    ],
)
def test_bad_config_raises(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        SafetyGoalEnv("point", **kwargs)


@pytest.mark.parametrize("robot", ["point", "sweep"])
@pytest.mark.parametrize("num_hazards", [1, 2, 3])
def test_fewer_hazards_than_slots_repeat_the_farthest(robot: str, num_hazards: int) -> None:
    """The obstacle-count sweep: 4 observed slots over 1-3 hazards, the same state width as 8."""
    env = SafetyGoalEnv(robot, num_hazards=num_hazards)
    assert (
        env.observation_space["observation"].shape
        == SafetyGoalEnv(robot).observation_space["observation"].shape
    )
    for task in env.validation_tasks()[:5]:
        obs, _ = env.reset(options={"task": task})
        rel = task.hazards - np.asarray(task.start_xy)
        dist = np.sort(np.linalg.norm(rel, axis=1))
        want = np.concatenate((dist, np.full(4 - num_hazards, dist[-1])))
        got = np.linalg.norm(obs["observation"][env.layout["hazards"]].reshape(4, 2), axis=1)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
        # the goal state's slots and the buffer-side cost follow the same rule
        goal = np.linalg.norm(obs["desired_goal"][env.layout["hazards"]].reshape(4, 2), axis=1)
        gd = np.sort(np.linalg.norm(task.hazards - np.asarray(task.goal_xy), axis=1))
        np.testing.assert_allclose(goal[:num_hazards], gd, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(goal[num_hazards:], gd[-1], rtol=1e-5, atol=1e-6)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert np.isfinite(info["clearance"])


def test_validation_tasks_without_hazards() -> None:
    """A hazard-free arena builds its own validation list (it once raised while comparing its
    placement fields with the default config's)."""
    env = SafetyGoalEnv("point", num_hazards=0, num_observed_hazards=0)
    tasks = env.validation_tasks()
    assert len(tasks) == env.config.num_validation_tasks
    assert all(t.hazards.shape == (0, 2) for t in tasks)
    assert SafetyGoalEnv("point").validation_tasks()[0] != tasks[0]


def test_bad_robot_and_task() -> None:
    with pytest.raises(ValueError, match="robot"):
        SafetyGoalEnv("tank")
    with pytest.raises(ValueError, match="timestep"):
        PointConfig(timestep=-1.0)
    env = SafetyGoalEnv("point")
    with pytest.raises(ValueError, match="hazards"):
        env.reset(options={"task": GoalTask.make(np.zeros((3, 2)), (0, 0), 0.0, (1, 1))})
    with pytest.raises(ValueError, match="GoalTask"):
        env.reset(options={"task": "task 3"})
    with pytest.raises(ValueError, match="finite"):
        GoalTask.make(np.zeros((8, 2)), (np.nan, 0), 0.0, (1, 1))
