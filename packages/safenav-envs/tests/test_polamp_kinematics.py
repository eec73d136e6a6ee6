"""Kinematic bicycle properties of the POLAMP simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from safenav_envs_strategies import actions, poses

from safenav_envs.polamp.config import KINEMATICS, PolampConfig, VehicleConfig, authors_config
from safenav_envs.polamp.env import PolampEnv
from safenav_envs.polamp.maps import load_builtin_map
from safenav_envs.polamp.simulator import PolampSimulator

SIM = PolampSimulator(PolampConfig(), load_builtin_map("corridors"))
VEH = SIM.config.vehicle

states = st.tuples(
    poses(),
    st.floats(-VEH.max_reverse_speed, VEH.max_speed),
    st.floats(-VEH.max_steer, VEH.max_steer),
).map(lambda t: np.array([[*t[0], t[1], t[2]]]))


@given(pose=poses(), steer=st.floats(-VEH.max_steer, VEH.max_steer), n=st.integers(1, 30))
def test_zero_action_at_rest_stays_at_rest(
    pose: tuple[float, float, float], steer: float, n: int
) -> None:
    state = np.array([[*pose, 0.0, steer]])
    for _ in range(n):
        state = SIM.step(state, np.zeros((1, 2)))
    np.testing.assert_array_equal(state[0, [0, 1, 3, 4]], [pose[0], pose[1], 0.0, steer])
    # the heading is unchanged up to the wrap into [−π, π) (π itself comes back as −π)
    assert math.remainder(state[0, 2] - pose[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert -math.pi <= state[0, 2] < math.pi


@given(state=states, seq=st.lists(actions, min_size=1, max_size=40))
def test_speed_and_steering_stay_within_limits(
    state: np.ndarray, seq: list[tuple[float, float]]
) -> None:
    for a in seq:
        state = SIM.step(state, np.clip(np.array([a]), -1, 1))
        assert -VEH.max_reverse_speed <= state[0, 3] <= VEH.max_speed
        assert -VEH.max_steer <= state[0, 4] <= VEH.max_steer
        assert -math.pi <= state[0, 2] < math.pi


@given(state=states, action=actions)
def test_heading_changes_only_when_moving(state: np.ndarray, action: tuple[float, float]) -> None:
    nxt = SIM.step(state, np.clip(np.array([action]), -1, 1))
    moved = nxt[0, 3] != 0.0
    turned = abs(math.remainder(nxt[0, 2] - state[0, 2], 2 * math.pi)) > 1e-12
    assert turned <= moved  # turning implies moving
    if nxt[0, 4] == 0.0:
        assert not turned


@given(state=states, action=actions)
def test_one_step_matches_the_bicycle_equations(
    state: np.ndarray, action: tuple[float, float]
) -> None:
    a = np.clip(np.array(action), -1, 1)
    x, y, th, v, g = state[0]
    v1 = min(max(v + a[0] * VEH.max_accel * VEH.dt, -VEH.max_reverse_speed), VEH.max_speed)
    g1 = min(max(g + a[1] * VEH.max_steer_rate * VEH.dt, -VEH.max_steer), VEH.max_steer)
    expected = [
        x + v1 * math.cos(th) * VEH.dt,
        y + v1 * math.sin(th) * VEH.dt,
        math.remainder(th + v1 * math.tan(g1) / VEH.wheelbase * VEH.dt, 2 * math.pi),
        v1,
        g1,
    ]
    got = SIM.step(state, a[None])[0]
    np.testing.assert_allclose(got[:2], expected[:2], atol=1e-12)
    assert math.remainder(got[2] - expected[2], 2 * math.pi) == pytest.approx(0, abs=1e-12)
    np.testing.assert_allclose(got[3:], expected[3:], atol=1e-12)


AUTHORS = PolampSimulator(authors_config(kinematics="authors"), load_builtin_map("corridors"))
A_VEH = AUTHORS.config.vehicle


@pytest.mark.parametrize(
    ("sim", "radius"),
    [(SIM, 2.85 / math.tan(math.radians(28.0))), (AUTHORS, 2.5 / math.sin(math.radians(45.0)))],
    ids=["rear_axle", "authors"],
)
def test_full_lock_circle_has_the_minimum_turning_radius(
    sim: PolampSimulator, radius: float
) -> None:
    """L / tan γ_max for the bicycle; L / sin γ_max for the authors' law, whose rear axle moves
    along θ + γ."""
    state = np.array([[20.0, 17.0, 0.0, 0.0, 0.0]])
    xs = []
    for _ in range(2000):
        state = sim.step(state, np.array([[1.0, 1.0]]))
        xs.append(state[0, :2].copy())
    pts = np.array(xs[-300:])  # steady state: full speed, full lock
    # least-squares circle (300 points are not a whole number of turns, so no mean centre)
    fit = np.linalg.lstsq(np.column_stack((2 * pts, np.ones(len(pts)))), (pts**2).sum(1))[0]
    assert sim.config.vehicle.min_turning_radius == pytest.approx(radius)
    assert np.linalg.norm(pts - fit[:2], axis=1) == pytest.approx(radius, rel=0.01)


@given(
    pose=poses(),
    v=st.floats(0.0, A_VEH.max_speed),
    g=st.floats(-A_VEH.max_steer, A_VEH.max_steer),
    action=actions,
)
def test_authors_kinematics_matches_their_equations(
    pose: tuple[float, float, float], v: float, g: float, action: tuple[float, float]
) -> None:
    """The SPEIS authors' ``Vehicle.dynamic``: the new speed and steering angle move the rear
    axle along θ + γ' and turn it by v' sin(γ') / L."""
    a = np.clip(np.array(action), -1, 1)
    x, y, th = pose
    v1 = min(max(v + a[0] * A_VEH.max_accel * A_VEH.dt, 0.0), A_VEH.max_speed)
    g1 = min(max(g + a[1] * A_VEH.max_steer_rate * A_VEH.dt, -A_VEH.max_steer), A_VEH.max_steer)
    expected = [
        x + v1 * math.cos(th + g1) * A_VEH.dt,
        y + v1 * math.sin(th + g1) * A_VEH.dt,
        math.remainder(th + v1 / A_VEH.wheelbase * math.sin(g1) * A_VEH.dt, 2 * math.pi),
    ]
    got = AUTHORS.step(np.array([[*pose, v, g]]), a[None])[0]
    np.testing.assert_allclose(got[:2], expected[:2], atol=1e-12)
    assert math.remainder(got[2] - expected[2], 2 * math.pi) == pytest.approx(0, abs=1e-12)
    np.testing.assert_allclose(got[3:], [v1, g1], atol=1e-12)
    # the rear axle slips off its heading, unlike the bicycle (checked on a step long enough for
    # its direction to survive rounding: a near-zero speed at y = 1 leaves only noise in y − 1)
    if v1 * A_VEH.dt > 1e-6 and abs(g1) > 1e-3:
        course = math.atan2(got[1] - y, got[0] - x)
        assert math.remainder(course - th - g1, 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_the_authors_car_with_the_bicycle_law_has_the_bicycle_radius() -> None:
    assert authors_config().vehicle.min_turning_radius == pytest.approx(2.5)  # L / tan 45°


def test_bad_kinematics_names_the_field_and_the_choices() -> None:
    assert KINEMATICS == ("rear_axle", "authors")
    with pytest.raises(
        ValueError, match=r"kinematics must be one of rear_axle, authors, got 'front'"
    ):
        VehicleConfig(kinematics="front")


@settings(max_examples=10)
@given(big=st.floats(1.0, 1e6), sign=st.sampled_from([-1.0, 1.0]))
def test_out_of_range_actions_are_clipped(big: float, sign: float) -> None:
    e1, e2 = PolampEnv(1), PolampEnv(1)
    e1.reset(seed=0)
    e2.reset(seed=0)
    o1 = e1.step(np.array([sign * big, -sign * big]))[0]
    o2 = e2.step(np.array([sign, -sign]))[0]
    np.testing.assert_array_equal(o1["observation"], o2["observation"])


@pytest.mark.parametrize("bad", [[math.nan, 0.0], [0.0, math.inf], [-math.inf, 1.0]])
def test_non_finite_actions_raise(bad: list[float]) -> None:
    env = PolampEnv(1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array(bad, dtype=np.float32))


def test_wrong_action_shape_raises() -> None:
    env = PolampEnv(1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"length": -1.0}, "length"),
        ({"max_steer": math.nan}, "max_steer"),
        ({"dt": 0.0}, "dt"),
        ({"max_reverse_speed": -1.0}, "max_reverse_speed"),
        ({"rear_overhang": 5.0}, "rear_overhang"),
    ],
)
def test_bad_vehicle_config_raises(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        VehicleConfig(**kwargs)


@given(pose=poses(), goal=poses())
def test_goal_in_car_frame(
    pose: tuple[float, float, float], goal: tuple[float, float, float]
) -> None:
    s = np.array([[*pose, 0.0, 0.0]])
    g = np.array([[*goal, 0.0, 0.0]])
    lidar = np.zeros((1, 39))
    rel = SIM.goal_in_car_frame(SIM.observation(s, lidar), SIM.observation(g, lidar))[0]
    # back to the world frame: pose + R(θ) · rel
    th = math.remainder(pose[2], 2 * math.pi)
    x = pose[0] + math.cos(th) * rel[0] - math.sin(th) * rel[1]
    y = pose[1] + math.sin(th) * rel[0] + math.cos(th) * rel[1]
    assert (x, y) == (pytest.approx(goal[0], abs=1e-4), pytest.approx(goal[1], abs=1e-4))
    assert math.remainder(th + rel[2] - goal[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-5)
