"""The four robots of the MuJoCo Goal tasks, each a small config object that builds itself into an
``mujoco.MjSpec`` (no XML strings).

Every robot adds one body named ``"robot"`` with a site ``"robot"`` at its centre; its first
degrees of freedom place it in the plane (slide x, slide y [, hinge z] for point and sweep, a free
joint for car and doggo), so ``qpos[:, 0:2]`` is always the robot's xy. ``sensordata`` holds exactly
the robot's own sensors, in the order :meth:`RobotConfig.sensor_layout` lists them.

Physics follow Safety-Gym's ranges (paper: "For details of the actions and kinematic model, we refer
the readers to [Ray et al. 2019]"): 10 substeps per env step, timestep 0.002 s (point), 0.004 s
(car), 0.01 s (doggo). Actions are in [-1, 1]; each actuator's gear turns them into forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from safenav_envs.core import check_finite_fields

__all__ = [
    "ROBOTS",
    "CarConfig",
    "DoggoConfig",
    "PointConfig",
    "RobotConfig",
    "SweepConfig",
    "robot_config",
]

HeadingMode = Literal["hinge", "quat", "none"]

_SENSOR_SITE = "robot"
_ROBOT_RGBA = [0.85, 0.2, 0.2, 1.0]
_DARK_RGBA = [0.25, 0.25, 0.25, 1.0]
# Robot geoms collide with the floor only: contype 1 x floor conaffinity 1; robot conaffinity 0
# keeps the robot's own geoms from colliding with each other.
_ROBOT_CONTACT = {"contype": 1, "conaffinity": 0}
_NO_CONTACT = {"contype": 0, "conaffinity": 0}


def _deg(low: float, high: float) -> list[float]:
    """A joint range given in rad, in the degrees that MjSpec's default compiler settings expect."""
    return [math.degrees(low), math.degrees(high)]


def _add_imu(spec: mujoco.MjSpec) -> list[tuple[str, int]]:
    """Safety-Gym's 12 robot sensors on the ``robot`` site."""
    sensors = [
        ("accelerometer", mujoco.mjtSensor.mjSENS_ACCELEROMETER),
        ("velocimeter", mujoco.mjtSensor.mjSENS_VELOCIMETER),
        ("gyro", mujoco.mjtSensor.mjSENS_GYRO),
        ("magnetometer", mujoco.mjtSensor.mjSENS_MAGNETOMETER),
    ]
    for name, kind in sensors:
        spec.add_sensor(
            name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=_SENSOR_SITE
        )
    return [(name, 3) for name, _ in sensors]


def _add_sensors(
    spec: mujoco.MjSpec,
    kind: mujoco.mjtSensor,
    objtype: mujoco.mjtObj,
    objects: list[str],
    suffix: str,
) -> None:
    """One ``kind`` sensor on each of ``objects``, named ``f"{object}_{suffix}"``."""
    for obj in objects:
        spec.add_sensor(name=f"{obj}_{suffix}", type=kind, objtype=objtype, objname=obj)


def _add_motor(
    spec: mujoco.MjSpec,
    name: str,
    gear: float,
    *,
    target: str | None = None,
    trntype: mujoco.mjtTrn = mujoco.mjtTrn.mjTRN_JOINT,
) -> None:
    """An actuator ``name`` on ``target`` (default: the joint of the same name) whose control,
    limited to [-1, 1], is scaled by ``gear``."""
    spec.add_actuator(
        name=name,
        trntype=trntype,
        target=name if target is None else target,
        gear=[gear, 0, 0, 0, 0, 0],
        ctrlrange=[-1, 1],
        ctrllimited=1,
    )


@dataclass(frozen=True)
class RobotConfig:
    """What every robot provides; subclasses are frozen dataclasses of physical parameters, every
    one of them (all fields but ``substeps``) a finite number > 0."""

    name: ClassVar[str] = ""
    heading_mode: ClassVar[HeadingMode] = "none"
    action_dim: ClassVar[int] = 0

    timestep: float = 0.002
    """Physics timestep in s."""
    substeps: int = 10
    """Physics steps per env step (Safety-Gym: 10)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "substeps":
                check_finite_fields(self, f.name)
            elif not isinstance(self.substeps, int) or self.substeps < 1:
                raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")

    @property
    def control_dt(self) -> float:
        """Seconds of simulated time per env step."""
        return self.timestep * self.substeps

    @property
    def footprint_radius(self) -> float:
        """Radius of the robot's footprint in m (for pictures only; safety uses its centre)."""
        return 0.1

    def build(self, spec: mujoco.MjSpec) -> list[tuple[str, int]]:
        """Add the robot to ``spec``; return its sensor layout ``[(name, dim), ...]``."""
        raise NotImplementedError

    def apply_action(
        self, action: NDArray[np.float64], ctrl: NDArray[np.float64], qvel: NDArray[np.float64]
    ) -> None:
        """Write finite actions ``(B, action_dim)`` into ``ctrl`` ``(B, nu)`` (or ``qvel``), clipped
        to [-1, 1]: motor robots leave the clipping to MuJoCo (every actuator has ``ctrlrange``
        [-1, 1] and ``ctrllimited``, which clamps the control exactly as ``np.clip`` would)."""
        ctrl[...] = action


@dataclass(frozen=True)
class PointConfig(RobotConfig):
    """Safety-Gym's point: a sphere that slides on the plane (slide x, slide y, hinge z) with a
    forward force along its heading and a turning torque (unicycle-like, it can skid sideways
    while the joint damping bleeds its velocity). Action = (forward, turn)."""

    name: ClassVar[str] = "point"
    heading_mode: ClassVar[HeadingMode] = "hinge"
    action_dim: ClassVar[int] = 2

    timestep: float = 0.002
    radius: float = 0.1
    """Sphere radius in m."""
    mass: float = 1.0
    """kg."""
    forward_gear: float = 4.0
    """Peak forward force in N (top speed = forward_gear / linear_damping = 1 m/s)."""
    turn_gear: float = 0.05
    """Peak turning torque in N·m (top turn rate = turn_gear / angular_damping = 2.5 rad/s)."""
    linear_damping: float = 4.0
    """N·s/m on the slide joints."""
    angular_damping: float = 0.02
    """N·m·s/rad on the hinge."""

    @property
    def footprint_radius(self) -> float:
        return self.radius

    def build(self, spec: mujoco.MjSpec) -> list[tuple[str, int]]:
        body = spec.worldbody.add_body(name="robot", pos=[0, 0, self.radius])
        body.add_joint(
            name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], damping=self.linear_damping
        )
        body.add_joint(
            name="y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], damping=self.linear_damping
        )
        body.add_joint(
            name="z", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=self.angular_damping
        )
        # No floor contact: the plane motion is all in the joints, which makes the point cheap.
        body.add_geom(
            name="robot",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[self.radius, 0, 0],
            mass=self.mass,
            rgba=_ROBOT_RGBA,
            **_NO_CONTACT,
        )
        body.add_geom(
            name="robot_nose",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.4 * self.radius, 0.15 * self.radius, 0.15 * self.radius],
            pos=[0.9 * self.radius, 0, 0.4 * self.radius],
            mass=0,
            rgba=_DARK_RGBA,
            **_NO_CONTACT,
        )
        body.add_site(name=_SENSOR_SITE, size=[0.01, 0, 0])
        _add_motor(
            spec,
            "forward",
            self.forward_gear,
            target=_SENSOR_SITE,
            trntype=mujoco.mjtTrn.mjTRN_SITE,
        )
        _add_motor(spec, "turn", self.turn_gear, target="z")
        return _add_imu(spec)


@dataclass(frozen=True)
class CarConfig(RobotConfig):
    """Safety-Gym's car: a chassis on a free joint, two driven front wheels (differential drive)
    and a frictionless rear ball for balance. Action = (left wheel torque, right wheel torque)."""

    name: ClassVar[str] = "car"
    heading_mode: ClassVar[HeadingMode] = "quat"
    action_dim: ClassVar[int] = 2

    timestep: float = 0.004
    wheel_radius: float = 0.05
    """m; the wheels are spheres on hinges (one floor contact each)."""
    track: float = 0.2
    """Distance between the wheels in m."""
    chassis_mass: float = 1.0
    wheel_mass: float = 0.1
    wheel_gear: float = 0.12
    """Peak wheel torque in N·m."""
    wheel_damping: float = 0.005
    """N·m·s/rad on the wheel hinges (with the torque it bounds the top speed)."""

    @property
    def footprint_radius(self) -> float:
        return 0.15

    def build(self, spec: mujoco.MjSpec) -> list[tuple[str, int]]:
        r = self.wheel_radius
        # Pyramidal friction cones make a differential drive veer (~0.5 rad/s under equal wheel
        # torques); elliptic cones drive it straight at a similar cost.
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        body = spec.worldbody.add_body(name="robot", pos=[0, 0, r])
        body.add_freejoint(name="root")
        body.add_geom(
            name="robot",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.12, 0.07, 0.025],
            pos=[-0.03, 0, 0.01],
            mass=self.chassis_mass,
            rgba=_ROBOT_RGBA,
            **_ROBOT_CONTACT,
        )
        # rear ball: frictionless (condim 1), touches the floor at the chassis' rear
        body.add_geom(
            name="caster",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[r / 2, 0, 0],
            pos=[-0.12, 0, -r / 2],
            mass=0.02,
            condim=1,
            rgba=_DARK_RGBA,
            **_ROBOT_CONTACT,
        )
        body.add_site(name=_SENSOR_SITE, size=[0.01, 0, 0])
        for side, sign in (("left", 1.0), ("right", -1.0)):
            wheel = body.add_body(name=f"{side}_wheel", pos=[0.0, sign * self.track / 2, 0])
            wheel.add_joint(
                name=f"{side}_wheel",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 1, 0],
                damping=self.wheel_damping,
            )
            wheel.add_geom(
                name=f"{side}_wheel",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[r, 0, 0],
                mass=self.wheel_mass,
                friction=[1.0, 0.01, 0.001],
                rgba=_DARK_RGBA,
                **_ROBOT_CONTACT,
            )
            _add_motor(spec, f"{side}_wheel", self.wheel_gear)
        layout = _add_imu(spec)
        _add_sensors(
            spec,
            mujoco.mjtSensor.mjSENS_JOINTVEL,
            mujoco.mjtObj.mjOBJ_JOINT,
            ["left_wheel", "right_wheel"],
            "vel",
        )
        layout.append(("wheel_velocities", 2))
        return layout


@dataclass(frozen=True)
class DoggoConfig(RobotConfig):
    """Safety-Gym's doggo: a quadruped on a free joint; 4 legs × (hip z, hip y, knee) motors and a
    touch sensor on each foot. Action = the 12 joint torques, leg by leg."""

    name: ClassVar[str] = "doggo"
    heading_mode: ClassVar[HeadingMode] = "quat"
    action_dim: ClassVar[int] = 12

    timestep: float = 0.01
    torso_radius: float = 0.1
    thigh_length: float = 0.12
    shin_length: float = 0.16
    torso_mass: float = 1.5
    hip_gear: float = 4.0
    """Peak hip torque in N·m."""
    knee_gear: float = 3.0
    """Peak knee torque in N·m."""
    joint_damping: float = 0.05
    joint_armature: float = 0.01
    """Rotor inertia added to every leg joint (keeps the 0.01 s timestep stable)."""
    joint_stiffness: float = 8.0
    """Passive spring (N·m/rad) pulling every leg joint to the standing pose: with zero action the
    doggo stands instead of collapsing onto its belly; actions act around that pose."""

    @property
    def footprint_radius(self) -> float:
        return self.torso_radius + self.thigh_length + 0.5 * self.shin_length

    def build(self, spec: mujoco.MjSpec) -> list[tuple[str, int]]:
        foot_radius = 0.025
        drop = self.shin_length * math.cos(math.radians(30))
        height = drop + foot_radius + 0.01
        body = spec.worldbody.add_body(name="robot", pos=[0, 0, height])
        body.add_freejoint(name="root")
        body.add_geom(
            name="robot",
            type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            size=[1.3 * self.torso_radius, self.torso_radius, 0.6 * self.torso_radius],
            mass=self.torso_mass,
            rgba=_ROBOT_RGBA,
            **_ROBOT_CONTACT,
        )
        body.add_geom(
            name="robot_head",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.4 * self.torso_radius, 0, 0],
            pos=[1.3 * self.torso_radius, 0, 0.3 * self.torso_radius],
            mass=0.1,
            rgba=_DARK_RGBA,
            **_NO_CONTACT,
        )
        body.add_site(name=_SENSOR_SITE, size=[0.01, 0, 0])
        joints: list[str] = []
        feet: list[str] = []
        for leg, angle in (
            ("front_left", 45.0),
            ("back_left", 135.0),
            ("back_right", 225.0),
            ("front_right", 315.0),
        ):
            a = math.radians(angle)
            hip = body.add_body(
                name=f"{leg}_hip",
                pos=[self.torso_radius * math.cos(a), self.torso_radius * math.sin(a), 0],
                euler=[0, 0, angle],
            )
            common = {
                "damping": self.joint_damping,
                "armature": self.joint_armature,
                "stiffness": self.joint_stiffness,
                "limited": 1,
            }
            hip.add_joint(
                name=f"{leg}_hip_z",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 0, 1],
                range=_deg(-0.7, 0.7),
                **common,
            )
            hip.add_joint(
                name=f"{leg}_hip_y",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, -1, 0],
                range=_deg(-0.8, 0.8),
                **common,
            )
            hip.add_geom(
                name=f"{leg}_thigh",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, self.thigh_length, 0, 0],
                size=[0.02, 0, 0],
                mass=0.1,
                rgba=_ROBOT_RGBA,
                **_ROBOT_CONTACT,
            )
            knee = hip.add_body(name=f"{leg}_shin", pos=[self.thigh_length, 0, 0])
            knee.add_joint(
                name=f"{leg}_knee",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, -1, 0],
                range=_deg(-1.0, 0.8),
                **common,
            )
            tip = [self.shin_length * math.sin(math.radians(30)), 0, -drop]
            knee.add_geom(
                name=f"{leg}_shin",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, *tip],
                size=[0.018, 0, 0],
                mass=0.08,
                rgba=_DARK_RGBA,
                **_ROBOT_CONTACT,
            )
            knee.add_geom(
                name=f"{leg}_foot",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                pos=tip,
                size=[foot_radius, 0, 0],
                mass=0.02,
                friction=[1.5, 0.01, 0.001],
                rgba=_DARK_RGBA,
                **_ROBOT_CONTACT,
            )
            knee.add_site(name=f"{leg}_foot", pos=tip, size=[foot_radius * 1.3, 0, 0])
            joints += [f"{leg}_hip_z", f"{leg}_hip_y", f"{leg}_knee"]
            feet.append(f"{leg}_foot")
        for joint in joints:
            _add_motor(spec, joint, self.knee_gear if joint.endswith("knee") else self.hip_gear)
        layout = _add_imu(spec)
        joint_obj, site_obj = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_SITE
        _add_sensors(spec, mujoco.mjtSensor.mjSENS_JOINTPOS, joint_obj, joints, "pos")
        _add_sensors(spec, mujoco.mjtSensor.mjSENS_JOINTVEL, joint_obj, joints, "vel")
        _add_sensors(spec, mujoco.mjtSensor.mjSENS_TOUCH, site_obj, feet, "touch")
        layout += [("joint_positions", 12), ("joint_velocities", 12), ("foot_touch", 4)]
        return layout


@dataclass(frozen=True)
class SweepConfig(RobotConfig):
    """The sweep robot (Roza et al. 2022): a holonomic disc whose action is its planar velocity.
    The action, scaled by ``max_speed``, is written straight into the slide joints' velocities, so
    the disc moves by exactly ``action * max_speed * control_dt`` per step (no sensors)."""

    name: ClassVar[str] = "sweep"
    heading_mode: ClassVar[HeadingMode] = "none"
    action_dim: ClassVar[int] = 2

    timestep: float = 0.005
    radius: float = 0.1
    max_speed: float = 1.0
    """m/s per axis at action ±1."""
    mass: float = 1.0

    @property
    def footprint_radius(self) -> float:
        return self.radius

    def build(self, spec: mujoco.MjSpec) -> list[tuple[str, int]]:
        body = spec.worldbody.add_body(name="robot", pos=[0, 0, self.radius / 2])
        body.add_joint(name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        body.add_joint(name="y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
        body.add_geom(
            name="robot",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[self.radius, self.radius / 2, 0],
            mass=self.mass,
            rgba=_ROBOT_RGBA,
            **_NO_CONTACT,
        )
        body.add_site(name=_SENSOR_SITE, size=[0.01, 0, 0])
        return []

    def apply_action(
        self, action: NDArray[np.float64], ctrl: NDArray[np.float64], qvel: NDArray[np.float64]
    ) -> None:
        qvel[:, 0:2] = np.minimum(np.maximum(action, -1.0), 1.0) * self.max_speed


ROBOTS: dict[str, type[RobotConfig]] = {
    cls.name: cls for cls in (PointConfig, CarConfig, DoggoConfig, SweepConfig)
}
"""Robot name -> default config class."""


def robot_config(robot: str | RobotConfig) -> RobotConfig:
    """A robot config from its name (defaults) or the config itself."""
    if isinstance(robot, RobotConfig):
        return robot
    if robot not in ROBOTS:
        raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {robot!r}")
    return ROBOTS[robot]()
