"""The compiled Goal-task scene of one robot and the vectorized maths every env step shares.

:class:`GoalScene` builds the MuJoCo model once from a robot config and a task config (``MjSpec``):
floor, arena border, hazards and goal (visual geoms only: they never collide, the safety rules are
geometric), lights and cameras. Hazards and goal are moved per episode by writing ``geom_pos``,
so the model is compiled once per env, never per reset.

Its functions work on batches (leading axis ``B``), so the single env (``B = 1``) and the batched
env run the very same arithmetic and agree bit for bit.

State layout (``observation``; ``desired_goal`` has the same layout, for the goal configuration):

======================  ===  ==========================================================
field                   dim  meaning
======================  ===  ==========================================================
``xy``                  2    robot centre, world frame (m)
``heading``             2    (cos θ, sin θ) of the robot's yaw θ (absent for sweep)
robot sensors           k    accelerometer, velocimeter, gyro, magnetometer (3 each, robot
                             frame) + car: 2 wheel velocities; doggo: 12 joint positions,
                             12 joint velocities, 4 foot touch forces (absent for sweep)
``hazards``             8    vectors to the 4 nearest hazard centres, nearest first, in the
                             robot's heading (yaw) frame (world frame for sweep: no heading)
======================  ===  ==========================================================

Dimensions: point 24, car 26, doggo 52, sweep 10 (goal-conditioned totals, state + goal: 48, 52,
104, 20; the paper's were 28, 42, 108, 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from safenav_envs.safety_gym.robots import RobotConfig
from safenav_envs.safety_gym.task import (
    GoalTask,
    GoalTaskConfig,
    generate_validation_tasks,
    sample_hazards,
    sample_task,
    shipped_validation_tasks,
)

__all__ = ["FrameViews", "GoalScene", "StateLayout", "goal_in_robot_frame"]

HAZARD_RGBA = [0.23, 0.35, 0.61, 1.0]
GOAL_RGBA = [0.12, 0.8, 0.25, 0.6]
_REST_SECONDS = 1.0


@dataclass(frozen=True)
class FrameViews:
    """Per-row pose inputs of :meth:`GoalScene.state` (views into sensordata)."""

    xy: NDArray[np.float64]
    """(B, 2) robot centre."""
    heading: NDArray[np.float64] | None
    """(B, 2) the robot's x-axis in the world xy-plane (None for sweep)."""
    axes: NDArray[np.float64] | None
    """(B, 2, 2) rows: the robot's x and y axes (world x, y components)."""
    robot: NDArray[np.float64]
    """(B, nsensor) the robot's own sensors."""
    xy_b: NDArray[np.float64] = field(init=False)
    axes_b: NDArray[np.float64] | None = field(init=False)

    def __post_init__(self) -> None:  # broadcast views, made once (they stay live)
        object.__setattr__(self, "xy_b", self.xy[:, None, :])
        object.__setattr__(self, "axes_b", None if self.axes is None else self.axes[:, None, :, :])


@dataclass(frozen=True)
class StateLayout:
    """Where each field lives in the state vector (and so in the goal vector)."""

    fields: dict[str, slice]
    """Field name -> slice; ``xy``, ``heading`` (if any), the robot's sensors, ``hazards``."""
    dim: int

    def __getitem__(self, name: str) -> slice:
        return self.fields[name]

    def describe(self) -> str:
        """One line per field, for docs and errors."""
        return "\n".join(f"{name:>18}: [{s.start}:{s.stop}]" for name, s in self.fields.items())


def goal_in_robot_frame(
    observation: NDArray[np.floating], desired_goal: NDArray[np.floating], layout: StateLayout
) -> NDArray[np.floating]:
    """The goal's xy relative to the robot, in the robot frame, ``(..., 2)``.

    The policy sees state and goal in world coordinates (the goal has the state's layout); this is
    the relative feature a learner may add in front of its networks (pure numpy; the same formula
    in torch is three lines). For sweep (no heading) it is the world-frame difference.
    """
    xy = layout["xy"]
    d = desired_goal[..., xy] - observation[..., xy]
    if "heading" not in layout.fields:
        return d
    h = observation[..., layout["heading"]]
    c, s = h[..., 0:1], h[..., 1:2]
    return np.concatenate(
        [c * d[..., 0:1] + s * d[..., 1:2], -s * d[..., 0:1] + c * d[..., 1:2]], axis=-1
    )


def _add_marker(
    body: mujoco.MjsBody, name: str, radius: float, half_height: float, rgba: list[float]
) -> None:
    """A cylinder that collides with nothing, standing on the floor at the body's origin (the
    env moves it by ``geom_pos``)."""
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[radius, half_height, 0],
        pos=[0, 0, half_height],
        rgba=rgba,
        contype=0,
        conaffinity=0,
    )


class GoalScene:
    """The model of one robot in the Goal arena, plus the batched state/safety functions."""

    def __init__(
        self,
        robot: RobotConfig,
        config: GoalTaskConfig,
        *,
        render_width: int = 480,
        render_height: int = 480,
    ) -> None:
        self.robot = robot
        self.config = config
        spec = mujoco.MjSpec()
        spec.modelname = f"safenav_{robot.name}_goal"
        spec.option.timestep = robot.timestep
        spec.visual.global_.offwidth = max(int(render_width), 64)
        spec.visual.global_.offheight = max(int(render_height), 64)
        spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
        half = config.arena_size / 2
        self._build_world(spec, half)
        # Frame sensors first: sensordata = [framepos (3), framexaxis (3), frameyaxis (3), robot's].
        # The state's xy, heading and robot-frame hazard vectors come from them, computed by MuJoCo
        # in C (so the single and the batched env share every transcendental function).
        frame = [("framepos", mujoco.mjtSensor.mjSENS_FRAMEPOS)]
        if robot.heading_mode != "none":
            frame += [
                ("framexaxis", mujoco.mjtSensor.mjSENS_FRAMEXAXIS),
                ("frameyaxis", mujoco.mjtSensor.mjSENS_FRAMEYAXIS),
            ]
        for name, kind in frame:
            spec.add_sensor(
                name=f"robot_{name}", type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="robot"
            )
        self.frame_dim = 3 * len(frame)
        sensor_layout = robot.build(spec)
        # a camera that follows the robot from behind-left, looking at its centre of mass
        spec.body("robot").add_camera(
            name="track",
            mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
            pos=[-0.6, -0.6, 0.7],
            xyaxes=[0.707, -0.707, 0, 0.45, 0.45, 0.77],
        )
        self.model = spec.compile()
        self.hazard_geoms = np.array(
            [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"hazard_{i}")
                for i in range(config.num_hazards)
            ],
            dtype=np.int64,
        )
        self.goal_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "goal")
        self.half_extent = half
        self.nsensor = int(self.model.nsensordata) - self.frame_dim
        """Number of the robot's own sensor values (after the frame sensors)."""

        fields: dict[str, slice] = {"xy": slice(0, 2)}
        pos = 2
        if robot.heading_mode != "none":
            fields["heading"] = slice(pos, pos + 2)
            pos += 2
        self._sensor_slice = slice(pos, pos + self.nsensor)
        for name, dim in sensor_layout:
            fields[name] = slice(pos, pos + dim)
            pos += dim
        if pos != self._sensor_slice.stop:
            raise RuntimeError(
                f"robot {robot.name} declared {pos - 2} sensor values, model has {self.nsensor}"
            )
        k = config.num_observed_hazards
        fields["hazards"] = slice(pos, pos + 2 * k)
        pos += 2 * k
        self.layout = StateLayout(fields, pos)
        self._mag_slice = fields.get("magnetometer")
        self._magnetic = np.asarray(self.model.opt.magnetic, dtype=np.float64).copy()
        self.rest_sensors = self._rest_sensors()
        self.fixed_hazards = (
            None
            if config.fixed_hazards_seed is None
            else sample_hazards(config, np.random.default_rng(config.fixed_hazards_seed))
        )
        self._validation: list[GoalTask] | None = None
        self._row_cache: dict[int, NDArray[np.intp]] = {}
        self._k = config.num_observed_hazards
        self._hazard_slice = self.layout["hazards"]
        self._quat = robot.heading_mode == "quat"

    # ------------------------------------------------------------------ model
    def _build_world(self, spec: mujoco.MjSpec, half: float) -> None:
        cfg = self.config
        spec.add_texture(
            name="grid",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
            rgb1=[0.92, 0.92, 0.9],
            rgb2=[0.84, 0.84, 0.82],
            width=256,
            height=256,
        )
        spec.add_material(
            name="grid", textures=["", "grid"], texrepeat=[cfg.arena_size, cfg.arena_size]
        )
        wb = spec.worldbody
        wb.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[half + 0.5, half + 0.5, 0.1],
            material="grid",
            contype=0,
            conaffinity=1,
            friction=[1.0, 0.005, 0.0001],
        )
        wb.add_light(
            name="top", pos=[0, 0, 6], dir=[0, 0, -1], diffuse=[0.6, 0.6, 0.6], castshadow=False
        )
        t = 0.03
        for i, (x, y, sx, sy) in enumerate(
            (
                (half + t, 0, t, half + 2 * t),
                (-half - t, 0, t, half + 2 * t),
                (0, half + t, half, t),
                (0, -half - t, half, t),
            )
        ):
            wb.add_geom(
                name=f"arena_edge_{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[x, y, 0.03],
                size=[sx, sy, 0.03],
                rgba=[0.3, 0.3, 0.3, 1],
                contype=0,
                conaffinity=0,
            )
        for i in range(cfg.num_hazards):
            _add_marker(wb, f"hazard_{i}", cfg.hazard_radius, 0.01, HAZARD_RGBA)
        _add_marker(wb, "goal", cfg.goal_radius, 0.15, GOAL_RGBA)
        wb.add_camera(
            name="overview",
            pos=[0, -1.25 * cfg.arena_size, 1.3 * cfg.arena_size],
            xyaxes=[1, 0, 0, 0, 0.72, 0.7],
        )
        wb.add_camera(name="top", pos=[0, 0, 1.45 * cfg.arena_size], xyaxes=[1, 0, 0, 0, 1, 0])

    def _rest_sensors(self) -> NDArray[np.float64]:
        """Sensor readings of the robot at rest at the origin, heading 0 (for goal states)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, data)
        n = max(1, round(_REST_SECONDS / self.model.opt.timestep))
        mujoco.mj_step(self.model, data, n)
        rest = np.array(data.sensordata[self.frame_dim :], dtype=np.float64)
        if self.robot.heading_mode == "none" or not self.nsensor:
            return rest
        vel = [
            f
            for f in ("velocimeter", "gyro", "wheel_velocities", "joint_velocities")
            if f in self.layout.fields
        ]
        for name in vel:
            s = self.layout[name]
            rest[s.start - self._sensor_slice.start : s.stop - self._sensor_slice.start] = 0.0
        return rest

    def set_layout(self, model: mujoco.MjModel, task: GoalTask) -> None:
        """Move hazard and goal geoms of ``model`` to ``task`` (rendering only; they never collide)."""
        model.geom_pos[self.hazard_geoms, :2] = task.hazards
        model.geom_pos[self.goal_geom, :2] = task.goal_xy

    def initial_qpos(self, task: GoalTask) -> NDArray[np.float64]:
        """qpos of the robot standing at the task's start."""
        qpos = np.array(self.model.qpos0, dtype=np.float64)
        qpos[0:2] = task.start_xy
        h = task.start_heading
        if self.robot.heading_mode == "hinge":
            qpos[2] = h
        elif self.robot.heading_mode == "quat":
            qpos[3:7] = (math.cos(h / 2), 0.0, 0.0, math.sin(h / 2))
        return qpos

    # ------------------------------------------------------------------ tasks
    def sample_task(self, rng: np.random.Generator) -> GoalTask:
        return sample_task(self.config, rng, self.fixed_hazards)

    def check_task(self, task: object) -> GoalTask:
        if not isinstance(task, GoalTask):
            raise ValueError(f"options['task'] must be a GoalTask, got {type(task).__name__}")
        if task.hazards.shape != (self.config.num_hazards, 2):
            raise ValueError(
                f"task.hazards must have shape ({self.config.num_hazards}, 2), got {task.hazards.shape}"
            )
        for name in ("hazards", "start_xy", "goal_xy"):
            value = np.asarray(getattr(task, name))
            if name != "hazards" and value.shape != (2,):
                raise ValueError(f"options['task'].{name} must have shape (2,), got {value.shape}")
            if value.dtype.kind not in "fiu" or not np.all(np.isfinite(value)):
                raise ValueError(f"options['task'].{name} must be finite numbers, got {value!r}")
        if not math.isfinite(task.start_heading):
            raise ValueError(
                f"options['task'].start_heading must be finite, got {task.start_heading!r}"
            )
        # what the step calls a collision must not hold at the start, nor at the goal
        half, radius = self.half_extent, self.config.hazard_radius
        for name in ("start_xy", "goal_xy"):
            xy = np.asarray(getattr(task, name), np.float64)
            if np.max(np.abs(xy)) > half:
                raise ValueError(
                    f"options['task'].{name} = {tuple(xy.tolist())} is outside the arena "
                    f"[-{half:g}, {half:g}]²"
                )
            if len(task.hazards):
                dist = np.hypot(*(task.hazards - xy).T)
                k = int(np.argmin(dist))
                if dist[k] < radius:
                    raise ValueError(
                        f"options['task'].{name} = {tuple(xy.tolist())} is inside hazard {k} "
                        f"at {tuple(task.hazards[k].tolist())} (radius {radius:g})"
                    )
        return task

    def validation_tasks(self) -> list[GoalTask]:
        """The fixed evaluation list: ``num_validation_tasks`` tasks drawn from ``validation_seed``
        (for the default geometry, the list shipped with the package)."""
        if self._validation is None:
            shipped = shipped_validation_tasks(self.config)
            self._validation = (
                generate_validation_tasks(self.config) if shipped is None else shipped
            )
        return list(self._validation)

    # ------------------------------------------------------------------ batched maths
    def frame_views(self, sensordata: NDArray[np.float64]) -> FrameViews:
        """Views of a ``(B, nsensordata)`` sensor array: xy, heading and axes, robot sensors."""
        b = sensordata.shape[0]
        xy = sensordata[:, 0:2]
        robot = sensordata[:, self.frame_dim :]
        if self.robot.heading_mode == "none":
            return FrameViews(xy, None, None, robot)
        axes = sensordata[:, 3:9].reshape(b, 2, 3)[:, :, 0:2]  # rows: robot x and y axes (world xy)
        return FrameViews(xy, sensordata[:, 3:5], axes, robot)

    def state(
        self, views: FrameViews, hazards: NDArray[np.float64], out: NDArray[np.float32]
    ) -> NDArray[np.float64]:
        """Fill ``out`` (B, dim) with the state; return the squared distances (B, n) to the hazards.

        The hazard vectors are the hazard centres relative to the robot, turned into the robot's
        frame by its yaw (the heading frame: for the planar point exactly its body frame), nearest
        first; they keep their lengths, so the cost can be recomputed from a state alone. With
        fewer hazards than slots the last slots repeat the farthest hazard.
        """
        xy = views.xy
        rel = hazards - views.xy_b  # (B, n, 2)
        d2: NDArray[np.float64] = np.add.reduce(rel * rel, axis=-1)  # (B, n)
        out[:, 0:2] = xy
        axes_b = views.axes_b
        if views.heading is not None:
            h = views.heading
            if self._quat:
                # a body that can tilt: the heading is its normalized projected x-axis, and the
                # hazard vectors are turned by the yaw only (so that they keep their lengths)
                h = h / np.sqrt(np.add.reduce(h * h, axis=1))[:, None]
                yaw_axes = np.stack((h, np.stack((-h[:, 1], h[:, 0]), axis=1)), axis=1)
                axes_b = yaw_axes[:, None, :, :]
            out[:, 2:4] = h
        if self.nsensor:
            out[:, self._sensor_slice] = views.robot
        k = self._k
        if k:
            order = np.argsort(d2, axis=1, kind="stable")[:, :k]
            if order.shape[1] < k:  # fewer hazards than slots: repeat the farthest
                order = np.concatenate(
                    (order, np.repeat(order[:, -1:], k - order.shape[1], axis=1)), axis=1
                )
            rows = self._row_cache.get(xy.shape[0])
            if rows is None:
                rows = self._row_cache[xy.shape[0]] = np.arange(xy.shape[0])[:, None]
            near = rel[rows, order]  # (B, k, 2)
            if axes_b is not None:  # world -> robot (yaw) frame: dot with each robot axis
                near = np.add.reduce(near[:, :, None, :] * axes_b, axis=-1)
            out[:, self._hazard_slice] = near.reshape(near.shape[0], 2 * k)
        return d2

    def safety(
        self, d2: NDArray[np.float64], xy: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(clearance (B,), collision (B,)): distance from the robot centre to the nearest hazard
        edge (negative inside one); collision = centre inside a hazard or outside the arena."""
        if d2.shape[1]:
            clearance = np.sqrt(np.minimum.reduce(d2, axis=1)) - self.config.hazard_radius
        else:
            clearance = np.full(d2.shape[0], np.inf)
        outside = np.maximum.reduce(np.abs(xy), axis=1) > self.half_extent
        return clearance, (clearance < 0.0) | outside

    def goal_state(self, tasks: list[GoalTask], out: NDArray[np.float32]) -> None:
        """Fill ``out`` (len(tasks), dim) with each goal configuration: the robot at rest at the goal,
        facing away from the start (the heading it would arrive with on a straight line)."""
        b = len(tasks)
        xy = np.array([t.goal_xy for t in tasks], dtype=np.float64)
        hazards = np.array([t.hazards for t in tasks], dtype=np.float64).reshape(b, -1, 2)
        robot = np.broadcast_to(self.rest_sensors, (b, self.nsensor)).copy()
        if self.robot.heading_mode == "none":
            views = FrameViews(xy, None, None, robot)
        else:
            angles = [
                math.atan2(t.goal_xy[1] - t.start_xy[1], t.goal_xy[0] - t.start_xy[0])
                for t in tasks
            ]
            cs = np.array([(math.cos(a), math.sin(a)) for a in angles], dtype=np.float64)
            c, s = cs[:, 0], cs[:, 1]
            axes = np.stack([np.stack([c, s], axis=1), np.stack([-s, c], axis=1)], axis=1)
            if self._mag_slice is not None:
                m = self._mag_slice.start - self._sensor_slice.start
                mx, my = self._magnetic[0], self._magnetic[1]
                robot[:, m] = c * mx + s * my
                robot[:, m + 1] = -s * mx + c * my
            views = FrameViews(xy, cs, axes, robot)
        self.state(views, hazards, out)

    def success(
        self, achieved: NDArray[np.floating], desired: NDArray[np.floating]
    ) -> NDArray[np.bool_]:
        """xy distance ≤ goal_radius, elementwise over any leading axes."""
        d = np.asarray(achieved)[..., 0:2] - np.asarray(desired)[..., 0:2]
        return np.asarray(np.sqrt(np.add.reduce(d * d, axis=-1)) <= self.config.goal_radius)
