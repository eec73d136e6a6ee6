"""The one-car fast path (Python scalars, grid-culled tables) equals the batched path bit for bit.

``PolampEnv.step`` uses ``PolampSimulator.step_one`` / ``observation_one`` / ``success_one`` and
``sim.sense`` of one pose goes through ``CarScene.sense_one``; the vector env uses the batched
methods. These tests compare the two on random states, actions, maps and poses (including the
awkward headings 0, ±π/2, π and tiny ones, and poses outside the world).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from safenav_envs_strategies import WORLD, SimAndPoses, sims_with_poses

from safenav_envs.polamp.config import PolampConfig, TaskConfig, authors_config
from safenav_envs.polamp.env import _action_one, check_action
from safenav_envs.polamp.geometry import CarScene
from safenav_envs.polamp.maps import PolampMap, builtin_map_names, load_builtin_map
from safenav_envs.polamp.simulator import PolampSimulator

SIM = PolampSimulator(PolampConfig(), load_builtin_map("corridors"))
VEH = SIM.config.vehicle

headings = st.one_of(
    st.floats(-4.0, 4.0),
    st.sampled_from([0.0, -0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi, 1e-300, -5e-324]),
)
wide_poses = st.tuples(st.floats(-3.0, WORLD + 3.0), st.floats(-3.0, WORLD + 3.0), headings)


def assert_one_equals_batched(sim: PolampSimulator, p: np.ndarray) -> None:
    batched = sim.sense(p) if len(p) > 1 else None
    for i in range(len(p)):
        one = sim.sense(p[i : i + 1])
        ref = batched if batched is not None else one
        j = i if batched is not None else 0
        np.testing.assert_array_equal(one.lidar[0], ref.lidar[j])
        assert one.clearance[0] == ref.clearance[j]
        assert one.collision[0] == ref.collision[j]
    # both batched variants (all rectangles / the per-car selection) agree too
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    centers = sim.body_centers(p)
    dense = sim.scene.sense(centers[:, 0], centers[:, 1], c, s, cull=False)
    culled = sim.scene.sense(centers[:, 0], centers[:, 1], c, s, cull=True)
    for i in range(len(p)):
        one = sim.sense(p[i : i + 1])
        for lidar, collision in (dense, culled):
            np.testing.assert_array_equal(one.lidar[0], lidar[i])
            assert one.collision[0] == collision[i]


@settings(max_examples=40)
@given(case=sims_with_poses(wide_poses))
def test_sense_one_equals_batched_on_random_maps(case: SimAndPoses) -> None:
    assert_one_equals_batched(*case)


def test_sense_one_equals_batched_on_the_shipped_maps() -> None:
    rng = np.random.default_rng(0)
    for name in builtin_map_names():
        world = load_builtin_map(name)
        sim = PolampSimulator(PolampConfig(), world)
        p = np.column_stack(
            [rng.uniform(-2, 42, 300), rng.uniform(-2, 42, 300), rng.uniform(-4, 4, 300)]
        )
        p[:20, 2] = 0.0  # beams exactly parallel to the axis-aligned rectangles
        p[20:40, 2] = math.pi / 2
        assert_one_equals_batched(sim, p)


@settings(max_examples=30)
@given(case=sims_with_poses(wide_poses))
def test_grid_culling_changes_no_bit(case: SimAndPoses) -> None:
    """The per-cell rectangle lists give the same bits as testing every rectangle."""
    sim, pose_list = case
    veh = sim.config.vehicle
    plain = CarScene(
        sim.rects, sim.beam_angles, veh.length / 2, veh.width / 2, sim.config.lidar.max_range
    )
    for x, y, theta in pose_list:
        c, s = math.cos(theta), math.sin(theta)
        cx, cy = x + veh.center_offset * c, y + veh.center_offset * s
        lidar_grid, hit_grid = sim.scene.sense_one(cx, cy, c, s)
        lidar_all, hit_all = plain.sense_one(cx, cy, c, s)
        np.testing.assert_array_equal(lidar_grid, lidar_all)
        assert hit_grid == hit_all


states = st.tuples(
    st.floats(-5.0, 45.0),
    st.floats(-5.0, 45.0),
    headings,
    st.floats(-VEH.max_reverse_speed, VEH.max_speed),
    st.floats(-VEH.max_steer, VEH.max_steer),
)
unit = st.floats(-1.0, 1.0)


AUTHORS = PolampSimulator(authors_config(kinematics="authors"), load_builtin_map("corridors"))


@settings(max_examples=400)
@given(sim=st.sampled_from([SIM, AUTHORS]), state=states, accel=unit, steer=unit)
def test_step_one_equals_step(
    sim: PolampSimulator,
    state: tuple[float, float, float, float, float],
    accel: float,
    steer: float,
) -> None:
    """Both motion laws (``VehicleConfig.kinematics``)."""
    got = sim.step_one(state, accel, steer)
    ref = sim.step(np.array([state]), np.array([[accel, steer]]))[0]
    assert got == tuple(ref.tolist())


@pytest.mark.parametrize("sim", [SIM, AUTHORS], ids=["rear_axle", "authors"])
def test_step_one_equals_step_on_many_random_states(sim: PolampSimulator) -> None:
    rng = np.random.default_rng(1)
    n = 5000
    st_ = np.column_stack(
        [
            rng.uniform(0, 40, n),
            rng.uniform(0, 40, n),
            rng.uniform(-math.pi, math.pi, n),
            rng.uniform(-VEH.max_reverse_speed, VEH.max_speed, n),
            rng.uniform(-VEH.max_steer, VEH.max_steer, n),
        ]
    )
    act = rng.uniform(-1, 1, (n, 2))
    ref = sim.step(st_, act)
    pairs = zip(st_.tolist(), act.tolist(), strict=True)
    got = np.array([sim.step_one(tuple(s), a[0], a[1]) for s, a in pairs])
    np.testing.assert_array_equal(got, ref)


@settings(max_examples=200)
@given(state=states, data=st.data())
def test_observation_decode_and_success_one_equal_batched(
    state: tuple[float, float, float, float, float], data: st.DataObject
) -> None:
    lidar = np.array(data.draw(st.lists(st.floats(0.0, 10.0), min_size=39, max_size=39)))
    vec = SIM.observation_one(state, lidar)
    ref = SIM.observation(np.array([state]), lidar[None])[0]
    np.testing.assert_array_equal(vec, ref)
    assert vec.dtype == ref.dtype
    assert SIM.decode_pose_one(vec) == tuple(SIM.decode_poses(vec).tolist())
    # success against goals near the tolerance circle (and far away)
    r = data.draw(st.one_of(st.floats(0.0, 3.0), st.sampled_from([1.0, 1.0 - 1e-9, 1.0 + 1e-9])))
    phi = data.draw(st.floats(-math.pi, math.pi))
    goal_state = (state[0] + r * math.cos(phi), state[1] + r * math.sin(phi), state[2], 0.0, 0.0)
    goal = SIM.observation_one(goal_state, lidar)
    for sim in (SIM, HEADING_SIM, SPEED_SIM):
        expected = bool(sim.success(vec, goal))
        got = sim.success_one(
            sim.decode_pose_one(vec), sim.decode_pose_one(goal), sim.speed_one(vec)
        )
        assert got == expected


HEADING_SIM = PolampSimulator(
    PolampConfig(task=TaskConfig(heading_tolerance=0.2)), load_builtin_map("corridors")
)
SPEED_SIM = PolampSimulator(
    PolampConfig(task=TaskConfig(min_goal_speed=0.01)), load_builtin_map("corridors")
)


@pytest.mark.parametrize("speed", [0.0, 0.01, 0.01 * (1 + 1e-6), -0.02, 0.5, 2.0])
def test_min_goal_speed_needs_the_car_to_move_on_both_paths(speed: float) -> None:
    lidar = np.full(39, 5.0)
    vec = SPEED_SIM.observation_one((20.0, 20.0, 0.0, speed, 0.0), lidar)
    moving = abs(SPEED_SIM.speed_one(vec)) > 0.01
    assert moving == (abs(speed) > 0.01 * (1 + 1e-7))  # the float32 vector keeps the speed
    goal = SPEED_SIM.observation_one((20.5, 20.0, 0.0, 0.0, 0.0), lidar)
    assert bool(SPEED_SIM.success(vec, goal)) == moving
    pose = SPEED_SIM.decode_pose_one(vec)
    goal_pose = SPEED_SIM.decode_pose_one(goal)
    assert SPEED_SIM.success_one(pose, goal_pose, SPEED_SIM.speed_one(vec)) == moving
    assert SPEED_SIM.success_one(pose, pose, SPEED_SIM.speed_one(vec)) == moving
    assert bool(SIM.success(vec, goal))  # without the rule the speed does not matter
    with pytest.raises(ValueError, match="needs the achieved speed"):
        SPEED_SIM.success_one(pose, goal_pose)


def test_success_one_at_the_tolerance_boundary() -> None:
    rng = np.random.default_rng(2)
    base = np.zeros(39)
    for _ in range(3000):
        x, y = rng.uniform(1, 39, 2)
        r = 1.0 + rng.choice([-1, 1]) * rng.choice([0.0, 1e-16, 1e-12, 1e-8, 1e-6, 1e-3])
        phi = rng.uniform(-math.pi, math.pi)
        a = SIM.observation_one((x, y, 0.0, 0.0, 0.0), base)
        g = SIM.observation_one((x + r * math.cos(phi), y + r * math.sin(phi), 0.0, 0.0, 0.0), base)
        assert SIM.success_one(SIM.decode_pose_one(a), SIM.decode_pose_one(g)) == bool(
            SIM.success(a, g)
        )


@pytest.mark.parametrize(
    "action",
    [
        np.array([0.3, -0.7], dtype=np.float32),
        np.array([2.0, -3.0]),
        [0.1, 0.2],
        (1, -1),
        np.array([1, 0], dtype=np.int64),
        np.array([-0.0, 0.0]),
    ],
)
def test_action_one_equals_check_action(action: object) -> None:
    assert _action_one(action) == tuple(check_action(action, (2,)).tolist())


@pytest.mark.parametrize(
    "action",
    [
        np.array([np.nan, 0.0]),
        [0.0, math.inf],
        np.zeros(3),
        [[1.0, 2.0, 3.0]],
        np.array([[0.5, 0.25]]),  # the exact shape (2,): no reshaping (issue 31)
        np.array([[0.5], [0.25]]),
    ],
)
def test_action_one_raises_like_check_action(action: object) -> None:
    with pytest.raises(ValueError, match="action must") as ours:
        _action_one(action)
    with pytest.raises(ValueError, match="action must") as theirs:
        check_action(action, (2,))
    assert str(ours.value) == str(theirs.value)


def test_grid_is_capped_on_huge_worlds_and_changes_no_bit() -> None:
    rng = np.random.default_rng(3)
    size = 1000.0
    rows = np.column_stack(
        [
            rng.uniform(20, size - 20, 60),
            rng.uniform(20, size - 20, 60),
            rng.uniform(-math.pi, math.pi, 60),
            rng.uniform(0.5, 8, 60),
            rng.uniform(0.5, 12, 60),
        ]
    )
    world = PolampMap(name="huge", bounds=(0.0, 0.0, size, size), obstacles=rows)
    sim = PolampSimulator(PolampConfig(), world)
    scene = sim.scene
    assert len(scene._cells) <= 1024
    veh = sim.config.vehicle
    plain = CarScene(
        sim.rects, sim.beam_angles, veh.length / 2, veh.width / 2, sim.config.lidar.max_range
    )
    for x, y in rows[:, :2] + rng.uniform(-6, 6, (60, 2)):
        theta = float(rng.uniform(-math.pi, math.pi))
        c, s = math.cos(theta), math.sin(theta)
        lidar_grid, hit_grid = scene.sense_one(float(x), float(y), c, s)
        lidar_all, hit_all = plain.sense_one(float(x), float(y), c, s)
        np.testing.assert_array_equal(lidar_grid, lidar_all)
        assert hit_grid == hit_all
