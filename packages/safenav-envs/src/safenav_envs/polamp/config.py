"""Typed, frozen configuration of the POLAMP car environment (all units SI: m, s, rad).

The defaults are the POLAMP / SPEIS values (paper, section "POLAMP environment"): a 4.2 m × 1.8 m
car with wheelbase 2.85 m, steering ≤ 28°, |a| ≤ 1.5 m/s², |ω| ≤ 1 rad/s, speed ≤ 2 m/s, dt 0.1 s,
39 lidar beams over 360° with 10 m range and the safety radius r_safety = 0.3 m.
:func:`agile_config` and :func:`authors_config` are the configs of the registered variants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from safenav_envs.core import check_finite_fields

__all__ = [
    "AGILE_MAX_STEER",
    "AUTHORS_MAX_EPISODE_STEPS",
    "AUTHORS_MIN_GOAL_SPEED",
    "AUTHORS_REWIND_STEPS",
    "DEFAULT_MAX_EPISODE_STEPS",
    "LidarConfig",
    "PolampConfig",
    "TaskConfig",
    "VehicleConfig",
    "agile_config",
    "authors_config",
]

DEFAULT_MAX_EPISODE_STEPS: dict[int, int] = {1: 300, 2: 600}
"""Step limit per level (registered as gymnasium's ``max_episode_steps``).

Sized to the longest task: ``tests/test_polamp_dataset.py`` checks that every train and
validation task's route, driven at the speed limit after accelerating from rest, takes at most
half of the limit (so a policy twice slower than the ideal still fits)."""

AUTHORS_MAX_EPISODE_STEPS = 250
"""Step limit of the ``"authors*"`` variants of ``SafeNav/PolampLevel1-v0``: the SPEIS authors' value
(``max_polamp_steps`` in ``polamp_env/configs/environment_configs.json``). Their tasks are short,
so it leaves about 4× the ideal driving time of the longest task, not the 2–3× of
:data:`DEFAULT_MAX_EPISODE_STEPS`; it is kept as they have it."""

AUTHORS_MIN_GOAL_SPEED = 0.01
"""``TaskConfig.min_goal_speed`` of the variants ``"authors-speed-rule"`` and ``"authors-kinematics"`` (and those built on it), m/s: the
SPEIS authors' HER relabelling counts a relabelled goal as reached only while the car moves
faster than this (``v > 0.01`` in ``sample_and_preprocess_batch`` of their
``ris_train_polamp_env.py``)."""

AUTHORS_REWIND_STEPS = 4
"""``TaskConfig.collision_rewind`` of the variant ``"authors-rewind"``: the SPEIS authors'
"teleport back on collision" puts the car back ``teleport_back_steps`` steps (their
``GCPOLAMPEnvironment.step``). The SPEIS config file that sets it is not public; 4 is the value
in the predecessor repository's config."""


KINEMATICS = ("rear_axle", "authors")
"""The motion laws of :attr:`VehicleConfig.kinematics`."""


@dataclass(frozen=True)
class VehicleConfig:
    """Kinematic bicycle car, reference point = middle of the rear axle.

    The body is a ``length`` × ``width`` rectangle whose rear edge is ``rear_overhang`` behind the
    rear axle; its centre is therefore ``length / 2 - rear_overhang`` ahead of the rear axle.

    ``kinematics`` picks the motion law of the reference point (:mod:`~safenav_envs.polamp.
    simulator` has both in full): ``"rear_axle"`` (default, the paper's text) moves it along the
    heading, ẋ = v cos θ, ẏ = v sin θ, θ̇ = v tan γ / L. ``"authors"`` is the law of the SPEIS
    authors' public POLAMP code (``Vehicle.dynamic`` in ``polamp_env/lib/structures.py`` of
    ``Gricha1/SPEIS``): ẋ = v cos(θ + γ), ẏ = v sin(θ + γ), θ̇ = v sin γ / L. That is the
    front-axle form of the bicycle applied to the rear-axle pose, so the body slips sideways at
    up to γ from its heading and starts a turn at once; it is not physical, and it is kept only to
    reproduce their results (the variant ``"authors-kinematics"``).
    """

    length: float = 4.2
    """Body length, m."""
    width: float = 1.8
    """Body width, m."""
    wheelbase: float = 2.85
    """Distance rear axle → front axle (L in θ̇ = v tan(γ) / L), m."""
    rear_overhang: float = 0.675
    """Distance rear bumper → rear axle, m (default: (length − wheelbase) / 2)."""
    max_steer: float = math.radians(28.0)
    """Steering angle limit |γ| ≤ max_steer, rad."""
    max_accel: float = 1.5
    """Linear acceleration for action[0] = ±1, m/s²."""
    max_steer_rate: float = 1.0
    """Steering rate for action[1] = ±1, rad/s."""
    max_speed: float = 2.0
    """Forward speed limit, m/s (the paper's v_max; configurable)."""
    max_reverse_speed: float = 2.0
    """Reverse speed limit (v ≥ −max_reverse_speed), m/s; 0 forbids reversing."""
    dt: float = 0.1
    """Integration step = env step, s."""
    kinematics: str = "rear_axle"
    """Motion law, one of :data:`KINEMATICS`: ``"rear_axle"`` or ``"authors"`` (class docstring)."""

    def __post_init__(self) -> None:
        if self.kinematics not in KINEMATICS:
            raise ValueError(
                f"VehicleConfig.kinematics must be one of {', '.join(KINEMATICS)}, "
                f"got {self.kinematics!r}"
            )
        check_finite_fields(
            self,
            "length",
            "width",
            "wheelbase",
            "max_steer",
            "max_accel",
            "max_steer_rate",
            "max_speed",
            "dt",
        )
        check_finite_fields(self, "rear_overhang", "max_reverse_speed", allow_zero=True)
        if self.max_steer >= math.pi / 2:
            raise ValueError(f"VehicleConfig.max_steer must be < π/2 rad, got {self.max_steer}")
        if self.rear_overhang >= self.length:
            raise ValueError(
                f"VehicleConfig.rear_overhang must be < length ({self.length}), "
                f"got {self.rear_overhang}"
            )

    @property
    def center_offset(self) -> float:
        """Distance from the rear axle to the body centre along the heading, m."""
        return self.length / 2.0 - self.rear_overhang

    @property
    def min_turning_radius(self) -> float:
        """Rear-axle turning radius at full steering, m: L / tan γ_max (``"rear_axle"``), or
        L / sin γ_max (``"authors"``: the rear axle moves along θ + γ, which turns at θ̇)."""
        if self.kinematics == "authors":
            return self.wheelbase / math.sin(self.max_steer)
        return self.wheelbase / math.tan(self.max_steer)


@dataclass(frozen=True)
class LidarConfig:
    """Pseudo-lidar: ``n_beams`` rays evenly over 360° around the heading, from the body centre.

    Beam i points at heading + i · 2π / n_beams (beam 0 straight ahead, counter-clockwise). A
    reading is the exact distance from the body centre to the first obstacle or world wall,
    capped at ``max_range``.
    """

    n_beams: int = 39
    """Number of beams (paper: N_beams = 39)."""
    max_range: float = 10.0
    """Range, m (paper: beam_max = 10 m)."""

    def __post_init__(self) -> None:
        if not isinstance(self.n_beams, int) or self.n_beams < 1:
            raise ValueError(f"LidarConfig.n_beams must be an int >= 1, got {self.n_beams!r}")
        check_finite_fields(self, "max_range")


@dataclass(frozen=True)
class TaskConfig:
    """Success, safety and collision rules.

    Success (``compute_terminated``) is ‖(x, y) − (x_g, y_g)‖ ≤ ``goal_tolerance`` measured at the
    rear axle, and, when ``heading_tolerance`` is not None, |wrap(θ − θ_g)| ≤ ``heading_tolerance``,
    and, when ``min_goal_speed`` is not None, |v| > ``min_goal_speed`` (the achieved state's speed).

    Why 1.0 m and no heading test by default (the paper uses 0.3 m): corridors are 4.5 m wide and
    the car 1.8 m, so the car's lateral freedom in a corridor is ±1.35 m; a 1 m disc therefore still
    means "arrive at that place of that corridor" (it cannot be met from a neighbouring corridor,
    which is ≥ 10 m away), while 0.3 m asks for centimetre-level lateral control that makes
    sparse-reward successes, and so HER's learning signal, much rarer early in training. Goals lie
    in straight corridor pieces with the heading of the corridor, so driving there forwards gives
    the right heading anyway. For the paper's setting use ``TaskConfig(goal_tolerance=0.3)``.
    """

    goal_tolerance: float = 1.0
    """Position tolerance of success, m (paper: 0.3 m)."""
    heading_tolerance: float | None = None
    """Heading tolerance of success, rad; None: heading is not checked."""
    min_goal_speed: float | None = None
    """Success also needs the car to move: |v| > this, m/s (read from the achieved vector, so
    ``compute_reward`` on relabelled goals applies it too); None: speed is not checked. With it,
    a car at rest never "reaches" the state it rests in, so hindsight relabelling cannot reward
    standing still (the SPEIS authors' relabel rule, :data:`AUTHORS_MIN_GOAL_SPEED`)."""
    safety_radius: float = 0.3
    """r_safety: cost = 1 when the lidar clearance (beam distance − the car's own extent along the
    beam) is ≤ this, m."""
    collision_rewind: int | None = None
    """None (default, the paper): a collision ends the episode. k ≥ 1: it does not. The car is put
    back where it was k steps before the colliding step (at the start if the episode is younger),
    at rest with its wheel angle kept, and the episode goes on; those k steps are forgotten, so a
    second collision goes back further. The colliding step still reports the collision: reward
    −100, ``info["collision"]``, and the cost and clearance of the pose that collided; its
    observation is the rewound pose. This is the SPEIS authors' "teleport back on collision"
    (:data:`AUTHORS_REWIND_STEPS`)."""

    def __post_init__(self) -> None:
        check_finite_fields(self, "goal_tolerance")
        check_finite_fields(self, "safety_radius", allow_zero=True)
        rewind = self.collision_rewind
        if rewind is not None and not (
            isinstance(rewind, int) and not isinstance(rewind, bool) and rewind >= 1
        ):
            raise ValueError(
                f"TaskConfig.collision_rewind must be None or an int >= 1, got {rewind!r}"
            )
        if self.heading_tolerance is not None:
            check_finite_fields(self, "heading_tolerance")
        if self.min_goal_speed is not None:
            check_finite_fields(self, "min_goal_speed", allow_zero=True)


@dataclass(frozen=True)
class PolampConfig:
    """Everything that defines a POLAMP env except the map and its tasks."""

    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    task: TaskConfig = field(default_factory=TaskConfig)

    def __post_init__(self) -> None:
        for f, kind in zip(fields(self), (VehicleConfig, LidarConfig, TaskConfig), strict=True):
            if not isinstance(getattr(self, f.name), kind):
                raise ValueError(
                    f"PolampConfig.{f.name} must be a {kind.__name__}, "
                    f"got {type(getattr(self, f.name)).__name__}"
                )

    @property
    def obs_dim(self) -> int:
        """Length of the state vector: n_beams lidar values + (x, y, θ, v, γ)."""
        return self.lidar.n_beams + 5


AGILE_MAX_STEER = math.radians(45.0)
"""Steering limit of the "agile" car: the 45° of the SPEIS authors' POLAMP car config."""


def agile_config() -> PolampConfig:
    """The config of the variant ``"agile"`` of ``SafeNav/PolampLevel<k>-v0``: the paper's car, map, tasks and rules
    except a 45° steering limit (as in the SPEIS authors' POLAMP code) and no reversing.

    With 28° the rear-axle turning radius is 5.36 m, so the 90° turns of the 4.5 m corridors
    leave centimetres to the inner corner unless the car swings wide first (a scripted
    centre-line driver collides on about half of the level-1 validation tasks); at 45° it is
    2.85 m. The authors' code also used a smaller, faster car, wider corridors, shorter tasks and a
    1.5 m goal tolerance; only the steering limit and the reverse gear change here, so the tasks,
    the collision rule and the observation stay exactly those of ``SafeNav/PolampLevel<k>-v0``.
    """
    return PolampConfig(vehicle=VehicleConfig(max_steer=AGILE_MAX_STEER, max_reverse_speed=0.0))


def authors_config(
    min_goal_speed: float | None = None,
    kinematics: str = "rear_axle",
    collision_rewind: int | None = None,
) -> PolampConfig:
    """The config of the variant ``"authors"``: the values of the SPEIS authors' public
    POLAMP code (``Gricha1/SPEIS``, ``polamp_env/configs/``), not those of the paper's text.
    the variant ``"authors-speed-rule"`` is ``authors_config(AUTHORS_MIN_GOAL_SPEED)``: the same
    plus their relabel rule that a goal counts as reached only while the car moves (v0, the
    default here, does not check the speed). the variant ``"authors-kinematics"`` is
    ``authors_config(AUTHORS_MIN_GOAL_SPEED, kinematics="authors")``: v1 with their motion law
    too (:class:`VehicleConfig`, ``kinematics``), under which the rear axle moves along θ + γ.
    the variant ``"authors-rewind"`` is v2 with ``collision_rewind=AUTHORS_REWIND_STEPS``
    (:class:`TaskConfig`: a collision puts the car back instead of ending the episode).

    Car (``car_configs.json``): body 3.8 m × 2.0 m (``length``, ``width``); wheelbase 2.5 m
    (``wheel_base``); steering ≤ 45° (``max_steer``); acceleration ±5 m/s² for action ±1
    (``max_acc``); steering rate ±15°/s = ±0.2618 rad/s for action ±1 (``max_ang_vel``, in
    degrees per second); speed 0 … 10 km/h = 0 … 2.78 m/s, so no reverse gear (``min_vel`` 0,
    ``max_vel`` 10, in km/h); dt 0.1 s (``delta_t``). Their config has no rear overhang; we use
    (length − wheelbase) / 2 = 0.65 m, the axles centred in the body as for our own car.

    Task rules: goal tolerance 1.5 m at the rear axle with no heading test (``SOFT_EPS`` in
    ``environment_configs.json``); safety radius 0.5 m (``safe_eps`` in ``car_configs.json``:
    they raise the cost when a beam reaches the car box inflated by it); 39 beams over 360° with
    a 10 m range (``n_beams``, ``MAX_DIST_LIDAR``). The step limit, 250 (``max_polamp_steps``),
    is :data:`AUTHORS_MAX_EPISODE_STEPS`. The map (``cross_dataset_test_level_1/obstacle_map0.txt``)
    and the tasks are the ``"authors"`` data set (:mod:`safenav_envs.polamp.build_data`).

    What stays ours: the kinematic model unless ``kinematics="authors"`` (rear-axle bicycle,
    θ̇ = v tan γ / L; theirs moves the rear axle along θ + γ and turns with v sin γ / L; both
    semi-implicit Euler with the new speed and steering angle), the lidar and the clearance
    measured from the body centre (theirs from the rear axle), the one-frame normalized 44-value observation, the world
    walls, which the lidar sees and which end the episode as a collision (for them leaving the
    bounds is a collision, but the lidar does not see the bounds), and the reward −1 / 0 / −100.

    Not replicated: their 4-frame observation stack (``frame_stack``) and their learned encoder
    (a learner's business); their exact task files (we generate our own with the same statistics);
    and two rules that SPEIS's own ``goal_environment_configs.json`` sets, a file we do not have
    (the two versions in the predecessor repository disagree): a 12° heading test of success
    (``ANGLE_EPS``, used only when ``is_terminal_angle`` is on) and "teleport back on collision"
    (the car is moved back 4 steps instead of the episode ending). Neither is applied in v0–v2;
    the second is ``collision_rewind``, on in the variant ``"authors-rewind"``.

    The speed rule of v1: theirs applies only to relabelled goals, ours (``min_goal_speed``)
    to every success, so that the step's reward and ``compute_reward`` stay one rule; a car that
    stops inside the goal disc has to move again to succeed.
    """
    return PolampConfig(
        vehicle=VehicleConfig(
            length=3.8,
            width=2.0,
            wheelbase=2.5,
            rear_overhang=0.65,
            max_steer=math.radians(45.0),
            max_accel=5.0,
            max_steer_rate=math.radians(15.0),
            max_speed=10.0 / 3.6,
            max_reverse_speed=0.0,
            dt=0.1,
            kinematics=kinematics,
        ),
        lidar=LidarConfig(n_beams=39, max_range=10.0),
        task=TaskConfig(
            goal_tolerance=1.5,
            heading_tolerance=None,
            safety_radius=0.5,
            min_goal_speed=min_goal_speed,
            collision_rewind=collision_rewind,
        ),
    )
