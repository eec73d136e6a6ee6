"""The obstacle-free, subgoal-relative views that Lyapunov-RRT's controller is trained in.

Lyapunov-RRT learns its controller and V in an obstacle-free copy of each env, on the state
relative to the current subgoal with the obstacle channels masked (docs/lyapunov_rrt.md, part 1;
the authors' ``goal_obs`` and ``ObstacleMaskWrapper``). Here that is two things, both made from
the envs' existing options (no new env id):

* **obstacle-free envs**: :func:`obstacle_free_goal_task_kwargs` (the Goal tasks'
  ``num_hazards=0``) and :func:`obstacle_free_polamp_kwargs` (a POLAMP ``world`` whose one
  obstacle, which :class:`~safenav_envs.polamp.maps.PolampMap` requires, is a 10 cm block in a
  far corner, and ``tasks`` whose goal lies within a subgoal step of the start);
* **the relative view** :class:`RelativeView` of an (observation, goal) pair, in the envs' own
  layouts, applied by the learner to every batch (so HER relabelling still acts on the absolute
  states): subgoal position − robot position first, then wrapped angle differences, then the
  robot's own channels; lidar and hazard channels are left out.

Numpy only (the learner applies the same indexing to tensors).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from safenav_envs.polamp.config import PolampConfig, TaskConfig
from safenav_envs.polamp.dataset import PolampTask, dataset_config, level_spec
from safenav_envs.polamp.maps import PolampMap, load_builtin_map

if TYPE_CHECKING:
    from safenav_envs.safety_gym.scene import StateLayout

__all__ = [
    "RelativeView",
    "goal_task_view",
    "obstacle_free_goal_task_kwargs",
    "obstacle_free_goal_tasks",
    "obstacle_free_polamp_kwargs",
    "polamp_view",
]


def _indices(name: str, values: Sequence[int]) -> tuple[int, ...]:
    out = tuple(int(v) for v in values)
    if any(v < 0 for v in out) or any(isinstance(v, bool) for v in values):
        raise ValueError(f"RelativeView.{name} must be indices >= 0, got {tuple(values)!r}")
    return out


@dataclass(frozen=True)
class RelativeView:
    """Which columns of an (observation, goal) pair make the controller's relative state.

    The view is [g[position] − s[position], wrap(g[angles] − s[angles]), s[keep]]: its first
    ``len(position)`` entries are the subgoal seen from the robot (what the Lyapunov loss calls
    the position part), and it is zero there exactly when the robot is on its subgoal."""

    position: tuple[int, ...] = (0, 1)
    """Columns of the position (the same in state and goal)."""
    angles: tuple[int, ...] = ()
    """Columns of angles whose difference is wrapped to [−period/2, period/2)."""
    angle_period: float = 2.0 * math.pi
    """Period of the ``angles`` columns in their units (POLAMP's θ/π: 2)."""
    keep: tuple[int, ...] = ()
    """Columns of the robot's own state kept as they are (speeds, headings, sensors)."""
    heading: tuple[int, ...] = ()
    """Empty, or the two columns (cos θ, sin θ) of the robot's heading: the position
    difference is then turned into the robot's frame, R(−θ)(g − s) (2-D positions only), so
    "ahead" and "to the left" are inputs, not products the networks must learn."""
    heading_angle: int | None = None
    """Or the one column holding the heading θ itself, in the units of ``angle_period`` (POLAMP's
    θ/π): the same turn into the robot's frame. At most one of ``heading`` and this."""
    position_scale: tuple[float, ...] = ()
    """Empty, or metres per observation unit of each ``position`` column (POLAMP's normalised
    x, y: the world's half extents): the difference is then in metres, so a controller's input
    does not depend on the size of the world it was trained in."""

    def __post_init__(self) -> None:
        for name in ("position", "angles", "keep", "heading"):
            object.__setattr__(self, name, _indices(name, getattr(self, name)))
        if not self.position:
            raise ValueError("RelativeView.position must name at least one column")
        scale = tuple(float(v) for v in self.position_scale)
        object.__setattr__(self, "position_scale", scale)
        if scale and (
            len(scale) != len(self.position) or not all(math.isfinite(v) and v > 0 for v in scale)
        ):
            raise ValueError(
                "RelativeView.position_scale must be empty or one finite number > 0 per position "
                f"column, got {scale!r} for position {self.position!r}"
            )
        if self.heading_angle is not None:
            if isinstance(self.heading_angle, bool) or not isinstance(self.heading_angle, int):
                raise ValueError(
                    f"RelativeView.heading_angle must be None or an index, got "
                    f"{self.heading_angle!r}"
                )
            if self.heading_angle < 0 or self.heading or len(self.position) != 2:
                raise ValueError(
                    "RelativeView.heading_angle must be an index >= 0, with no heading columns "
                    f"and a 2-D position, got heading_angle {self.heading_angle!r}, heading "
                    f"{self.heading!r}, position {self.position!r}"
                )
        if self.heading and (len(self.heading) != 2 or len(self.position) != 2):
            raise ValueError(
                "RelativeView.heading must name 2 columns (cos, sin) for a 2-D position, got "
                f"heading {self.heading!r} and position {self.position!r}"
            )
        columns = (*self.position, *self.angles, *self.keep)
        if len(set(columns)) != len(columns):
            raise ValueError(f"RelativeView columns must be distinct, got {columns}")
        if not (math.isfinite(self.angle_period) and self.angle_period > 0):
            raise ValueError(f"RelativeView.angle_period must be > 0, got {self.angle_period!r}")

    @property
    def dim(self) -> int:
        """Width of the relative state."""
        return len(self.position) + len(self.angles) + len(self.keep)

    @property
    def width(self) -> int:
        """The smallest observation width the view fits."""
        angle: tuple[int, ...] = () if self.heading_angle is None else (int(self.heading_angle),)
        return 1 + max((*self.position, *self.angles, *self.keep, *self.heading, *angle))

    def apply(self, obs: NDArray[Any], goal: NDArray[Any]) -> NDArray[np.float32]:
        """The relative states (..., dim) of observations and goals (..., obs_dim)."""
        obs, goal = np.asarray(obs, np.float32), np.asarray(goal, np.float32)
        if obs.shape != goal.shape or obs.shape[-1] < self.width:
            raise ValueError(
                f"obs and goal must have the same shape (..., >= {self.width}), "
                f"got {obs.shape} and {goal.shape}"
            )
        pos, ang = list(self.position), list(self.angles)
        half = 0.5 * self.angle_period
        turn = np.mod(goal[..., ang] - obs[..., ang] + half, self.angle_period) - half
        delta = goal[..., pos] - obs[..., pos]
        if self.position_scale:
            delta = delta * np.asarray(self.position_scale, np.float32)
        if self.heading or self.heading_angle is not None:
            if self.heading:
                c, s = obs[..., self.heading[0]], obs[..., self.heading[1]]
            else:
                theta = obs[..., self.heading_angle] * np.float32(2.0 * math.pi / self.angle_period)
                c, s = np.cos(theta), np.sin(theta)
            dx, dy = delta[..., 0], delta[..., 1]
            delta = np.stack([c * dx + s * dy, c * dy - s * dx], axis=-1)
        parts = [delta, turn, obs[..., list(self.keep)]]
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def sink(self, goals: NDArray[Any]) -> NDArray[np.float32]:
        """Sink states: the relative state of a robot at rest on its goal, (K, dim)."""
        goals = np.asarray(goals, np.float32).reshape(-1, np.shape(goals)[-1])
        return self.apply(goals, goals)


def polamp_view(
    config: PolampConfig | None = None, world_half: Sequence[float] | None = None
) -> RelativeView:
    """POLAMP's view, no lidar. Without ``world_half``: Δx, Δy and the wrapped Δθ in the
    observation's normalised units (world frame), then v and γ. With the world's half extents
    (m; ``env.unwrapped.sim.world_half``): Δx, Δy in metres in the car's frame (x forward, y
    left), then v and γ, and no Δθ (the subgoals on a path have no heading of their own: the
    level's success test has none, ``TaskConfig.heading_tolerance``) — Lyapunov-RRT's view."""
    n = (config if config is not None else dataset_config("paper")).lidar.n_beams
    if world_half is None:
        return RelativeView(
            position=(n, n + 1), angles=(n + 2,), angle_period=2.0, keep=(n + 3, n + 4)
        )
    return RelativeView(
        position=(n, n + 1),
        angle_period=2.0,
        keep=(n + 3, n + 4),
        heading_angle=n + 2,
        position_scale=tuple(float(v) for v in world_half),
    )


def goal_task_view(layout: StateLayout, *, body_frame: bool = True) -> RelativeView:
    """A Goal robot's view: Δx, Δy (in the robot's frame when ``body_frame`` and the robot has
    a heading, else the world's), then every robot channel but ``xy`` and the hazard vectors
    (heading, accelerometer, velocimeter, gyro, magnetometer, joints)."""
    own = [
        i
        for name, columns in layout.fields.items()
        if name not in ("xy", "hazards")
        for i in range(columns.start, columns.stop)
    ]
    xy = layout["xy"]
    heading: tuple[int, ...] = ()
    if body_frame and "heading" in layout.fields:
        h = layout["heading"]
        heading = (h.start, h.start + 1)
    return RelativeView(position=(xy.start, xy.start + 1), keep=tuple(own), heading=heading)


def obstacle_free_goal_task_kwargs() -> dict[str, Any]:
    """``SafetyGoalEnv`` / ``gymnasium.make("SafeNav/PointGoal-v0", ...)`` overrides for an
    arena without hazards (the hazard channels then have width 0)."""
    return {"num_hazards": 0, "num_observed_hazards": 0}


def obstacle_free_goal_tasks(
    rng: np.random.Generator,
    n: int,
    *,
    half_extent: float,
    min_distance: float = 0.3,
    max_distance: float = 1.5,
) -> list[Any]:
    """``n`` hazard-free Goal tasks whose goal lies ``min_distance``–``max_distance`` m from the
    start in a uniform direction, both inside [−``half_extent``, ``half_extent``]², uniform start
    heading: the short-range subgoals the monitor hands out, as a held-out set for the
    controller (the env's own validation set is for the full-range task)."""
    from safenav_envs.safety_gym.task import GoalTask

    if not 0.0 < min_distance <= max_distance:
        raise ValueError(
            f"need 0 < min_distance <= max_distance, got {min_distance!r}, {max_distance!r}"
        )
    if not (math.isfinite(half_extent) and half_extent > 0):
        raise ValueError(f"half_extent must be finite and > 0, got {half_extent!r}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    out: list[Any] = []
    while len(out) < n:
        start = rng.uniform(-half_extent, half_extent, 2)
        bearing = rng.uniform(-math.pi, math.pi)
        distance = rng.uniform(min_distance, max_distance)
        goal = start + distance * np.array([math.cos(bearing), math.sin(bearing)])
        if np.abs(goal).max() > half_extent:
            continue  # redraw: clipping would shorten the task
        out.append(GoalTask.make(np.zeros((0, 2)), start, rng.uniform(-math.pi, math.pi), goal))
    return out


def obstacle_free_polamp_kwargs(
    rng: np.random.Generator,
    *,
    level: int = 1,
    dataset: str = "paper",
    tasks: int = 1000,
    max_distance: float = 5.0,
    min_distance: float = 1.5,
    margin: float = 6.0,
    goal_tolerance: float | None = None,
) -> dict[str, Any]:
    """``PolampEnv`` kwargs (``world``, ``tasks``, ``validation_tasks``) for an obstacle-free copy
    of a level's world: the level's bounds with one 10 cm block in the far corner (a map needs
    an obstacle), and ``tasks`` start/goal pairs ``min_distance``–``max_distance`` m apart (the
    monitor's subgoal step: SPEIS paper step_max 5 m) with uniform headings, the first half of
    them for training and the rest for validation. Starts and goals keep ``margin`` m from the
    world's edge, so they never touch the block or the border. ``goal_tolerance``: the success
    radius, m (``TaskConfig.goal_tolerance``; None: the env's default, 1 m)."""
    if not 0.0 < min_distance <= max_distance:
        raise ValueError(
            f"need 0 < min_distance <= max_distance, got {min_distance!r}, {max_distance!r}"
        )
    if tasks < 2:
        raise ValueError(f"tasks must be >= 2 (train and validation), got {tasks!r}")
    x0, y0, x1, y1 = load_builtin_map(level_spec(level, dataset).map_name).bounds
    if x1 - x0 <= 2 * margin or y1 - y0 <= 2 * margin:
        raise ValueError(f"margin {margin} m leaves no room in the world {(x0, y0, x1, y1)}")
    world = PolampMap(
        name=f"obstacle-free level {level}",
        bounds=(x0, y0, x1, y1),
        obstacles=np.array([[x1 - 0.1, y1 - 0.1, 0.0, 0.1, 0.1]]),
    )
    starts = np.column_stack(
        [rng.uniform(x0 + margin, x1 - margin, tasks), rng.uniform(y0 + margin, y1 - margin, tasks)]
    )
    distance = rng.uniform(min_distance, max_distance, tasks)
    bearing = rng.uniform(-math.pi, math.pi, tasks)
    goals = starts + distance[:, None] * np.column_stack([np.cos(bearing), np.sin(bearing)])
    goals = np.clip(goals, [x0 + margin, y0 + margin], [x1 - margin, y1 - margin])
    headings = rng.uniform(-math.pi, math.pi, (tasks, 2))
    pairs = [
        PolampTask(
            start=(float(s[0]), float(s[1]), float(h[0])),
            goal=(float(g[0]), float(g[1]), float(h[1])),
        )
        for s, g, h in zip(starts, goals, headings, strict=True)
    ]
    half = tasks // 2
    out: dict[str, Any] = {"world": world, "tasks": pairs[:half], "validation_tasks": pairs[half:]}
    if goal_tolerance is not None:
        out["config"] = PolampConfig(task=TaskConfig(goal_tolerance=goal_tolerance))
    return out
