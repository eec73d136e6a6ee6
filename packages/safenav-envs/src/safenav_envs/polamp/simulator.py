"""The batched POLAMP simulator: kinematic bicycle, lidar, collision, cost, observation layout.

One :class:`PolampSimulator` steps N cars with one set of numpy operations (the vector env). The
single env uses the one-car forms — :meth:`~PolampSimulator.step_one`,
:meth:`~PolampSimulator.observation_one`, :meth:`~PolampSimulator.success_one` in Python floats,
and :meth:`~PolampSimulator.sense` of one pose, which goes through
:meth:`~safenav_envs.polamp.geometry.CarScene.sense_one` — that perform the same IEEE operations in
the same order, so both compute exactly the same numbers (tested bit for bit).

State ``(N, 5)``: (x, y, θ, v, γ) — rear-axle position in m, heading in rad (wrapped to [−π, π)),
speed in m/s, steering angle in rad. Kinematic bicycle from the rear axle (paper, "Navigation
Problem"): ẋ = v cos θ, ẏ = v sin θ, θ̇ = v tan(γ) / L, integrated with semi-implicit Euler:

    v' = clip(v + a·dt, −v_rev, v_max),   γ' = clip(γ + ω·dt, −γ_max, γ_max),
    x' = x + v'·cos θ·dt,  y' = y + v'·sin θ·dt,  θ' = θ + v'·tan(γ')/L·dt,

with a = action[0]·a_max and ω = action[1]·ω_max (actions clipped to [−1, 1]). With
``VehicleConfig.kinematics = "authors"`` (the SPEIS authors' code,
the variant ``"authors-kinematics"``) the last line is

    x' = x + v'·cos(θ + γ')·dt,  y' = y + v'·sin(θ + γ')·dt,  θ' = θ + v'·sin(γ')/L·dt.

Observation / goal vector (``n_beams + 5`` float32 values, paper: 39 + 5 = 44 per vector):

========================  ==========================================  =================
entries                   meaning                                     normalization
========================  ==========================================  =================
0 … n_beams−1             lidar reading of beam i, from body centre   / max_range → [0, 1]
n_beams, n_beams+1        rear-axle x, y                              (p − centre) / (size / 2)
n_beams+2                 heading θ                                   / π → [−1, 1)
n_beams+3                 speed v                                     / v_max
n_beams+4                 steering angle γ                            / γ_max → [−1, 1]
========================  ==========================================  =================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.geometry import CarScene, beam_self_extent
from safenav_envs.polamp.maps import PolampMap

__all__ = ["PolampSimulator", "Sensing"]


@dataclass(frozen=True)
class Sensing:
    """What the car senses in N states."""

    lidar: NDArray[np.float64]
    """(N, B) beam distances from the body centre, m."""
    clearance: NDArray[np.float64]
    """(N,) min over beams of (reading − the car's own extent along the beam), m (paper: l_min)."""
    collision: NDArray[np.bool_]
    """(N,) body intersects an obstacle or is not inside the world."""


class PolampSimulator:
    """Vectorized POLAMP physics and sensing for one map and one configuration."""

    def __init__(self, config: PolampConfig, world: PolampMap) -> None:
        self.config = config
        self.world = world
        self.rects = world.collision_rectangles()
        veh = config.vehicle
        n = config.lidar.n_beams
        self.beam_angles = 2.0 * np.pi * np.arange(n) / n
        self._beam_cos = np.cos(self.beam_angles)
        self._beam_sin = np.sin(self.beam_angles)
        self.half_extents = np.array([veh.length / 2.0, veh.width / 2.0])
        self._accel_step = veh.max_accel * veh.dt
        self._authors_kinematics = veh.kinematics == "authors"
        self._steer_step = veh.max_steer_rate * veh.dt
        self.self_extent = beam_self_extent(self.beam_angles, veh.length / 2.0, veh.width / 2.0)
        x_min, y_min, x_max, y_max = world.bounds
        self.world_center = np.array([(x_min + x_max) / 2.0, (y_min + y_max) / 2.0])
        self.world_half = np.array([(x_max - x_min) / 2.0, (y_max - y_min) / 2.0])
        self.obs_dim = config.obs_dim
        self.scene = CarScene(
            self.rects,
            self.beam_angles,
            veh.length / 2.0,
            veh.width / 2.0,
            config.lidar.max_range,
            bounds=world.bounds,
        )
        # obs = (raw - offset) * scale, raw = (lidar..., x, y, θ, v, γ)
        self._obs_offset = np.concatenate([np.zeros(n), self.world_center, [0.0, 0.0, 0.0]])
        self._obs_scale = np.concatenate(
            [
                np.full(n, 1.0 / config.lidar.max_range),
                1.0 / self.world_half,
                [1.0 / math.pi, 1.0 / veh.max_speed, 1.0 / veh.max_steer],
            ]
        )
        # the same scale factors as Python floats, for the one-car path
        tol = config.task.goal_tolerance
        self._tol2_lo, self._tol2_hi = (tol * (1 - 1e-6)) ** 2, (tol * (1 + 1e-6)) ** 2
        self._lidar_scale = float(self._obs_scale[0])
        self._cx, self._cy = (float(v) for v in self._obs_offset[n : n + 2])
        self._sx, self._sy, self._s_theta, self._s_speed, self._s_steer = (
            float(v) for v in self._obs_scale[n:]
        )

    # ------------------------------------------------------------------ dynamics
    def step(self, state: NDArray[np.float64], action: NDArray[np.float64]) -> NDArray[np.float64]:
        """Next states ``(N, 5)`` from states ``(N, 5)`` and actions ``(N, 2)`` in [−1, 1]."""
        veh = self.config.vehicle
        theta = state[:, 2]
        out = np.empty_like(state)
        # (np.minimum/np.maximum: np.clip's Python overhead dominates at N = 1)
        v_new = np.minimum(
            np.maximum(state[:, 3] + action[:, 0] * self._accel_step, -veh.max_reverse_speed),
            veh.max_speed,
        )
        g_new = np.minimum(
            np.maximum(state[:, 4] + action[:, 1] * self._steer_step, -veh.max_steer),
            veh.max_steer,
        )
        ds = v_new * veh.dt
        if self._authors_kinematics:
            course = theta + g_new
            out[:, 0] = state[:, 0] + ds * np.cos(course)
            out[:, 1] = state[:, 1] + ds * np.sin(course)
            turn = ds * np.sin(g_new) / veh.wheelbase
        else:
            out[:, 0] = state[:, 0] + ds * np.cos(theta)
            out[:, 1] = state[:, 1] + ds * np.sin(theta)
            turn = ds * np.tan(g_new) / veh.wheelbase
        out[:, 2] = np.mod(theta + turn + np.pi, 2 * np.pi) - np.pi
        out[:, 3] = v_new
        out[:, 4] = g_new
        return out

    def step_one(
        self, state: tuple[float, float, float, float, float], accel: float, steer: float
    ) -> tuple[float, float, float, float, float]:
        """:meth:`step` for one car in Python floats, bitwise the same numbers (tested).

        ``accel``, ``steer``: the action, already clipped to [−1, 1]. ``math.cos`` / ``math.sin``
        equal ``np.cos`` / ``np.sin`` (libm); ``tan`` goes through ``np.tan`` (which may differ
        from ``math.tan`` in the last bit).
        """
        veh = self.config.vehicle
        x, y, theta, v, gamma = state
        v_new = min(max(v + accel * self._accel_step, -veh.max_reverse_speed), veh.max_speed)
        g_new = min(max(gamma + steer * self._steer_step, -veh.max_steer), veh.max_steer)
        ds = v_new * veh.dt
        if self._authors_kinematics:
            course = theta + g_new
            x_new, y_new = x + ds * math.cos(course), y + ds * math.sin(course)
            turn = ds * math.sin(g_new) / veh.wheelbase
        else:
            x_new, y_new = x + ds * math.cos(theta), y + ds * math.sin(theta)
            turn = ds * float(np.tan(g_new)) / veh.wheelbase
        return (
            x_new,
            y_new,
            (theta + turn + math.pi) % (2 * math.pi) - math.pi,
            v_new,
            g_new,
        )

    # ------------------------------------------------------------------ sensing
    def body_centers(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Body centres ``(N, 2)`` of rear-axle poses ``(N, ≥3)``."""
        off = self.config.vehicle.center_offset
        return poses[:, :2] + off * np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], axis=1)

    def sense(self, poses: NDArray[np.float64]) -> Sensing:
        """Lidar, clearance and collision at rear-axle poses ``(N, ≥3)``.

        One pose goes through :meth:`CarScene.sense_one` (Python scalars for the pose, no
        broadcasting set-up), several through :meth:`CarScene.sense`: bitwise the same numbers.
        """
        off = self.config.vehicle.center_offset
        if poses.shape[0] == 1:
            x, y, theta = poses[0, :3].tolist()
            c, s = math.cos(theta), math.sin(theta)  # == np.cos / np.sin (both libm; tested)
            cx, cy = x + off * c, y + off * s
            lidar_1, hit = self.scene.sense_one(cx, cy, c, s)
            x_min, y_min, x_max, y_max = self.world.bounds
            # beyond the (finite) walls nothing is hit: a centre outside the world collides too
            hit = hit or not (x_min <= cx <= x_max and y_min <= cy <= y_max)
            return Sensing(
                lidar=lidar_1[None],
                clearance=(lidar_1 - self.self_extent).min(keepdims=True),
                collision=np.array([hit]),
            )
        cos, sin = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        cx, cy = poses[:, 0] + off * cos, poses[:, 1] + off * sin
        lidar, collision = self.scene.sense(cx, cy, cos, sin)
        x_min, y_min, x_max, y_max = self.world.bounds
        inside = (cx >= x_min) & (cx <= x_max) & (cy >= y_min) & (cy <= y_max)
        clearance = (lidar - self.self_extent).min(axis=1)
        return Sensing(lidar=lidar, clearance=clearance, collision=collision | ~inside)

    # ------------------------------------------------------------------ observation layout
    def observation(
        self, state: NDArray[np.float64], lidar: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        """Normalized state vectors ``(N, obs_dim)`` (module docstring)."""
        raw = np.concatenate([lidar, state], axis=1)
        n = lidar.shape[1]
        raw[:, n + 2] = wrap_angle(raw[:, n + 2])  # task headings may come unwrapped
        out: NDArray[np.float32] = ((raw - self._obs_offset) * self._obs_scale).astype(np.float32)
        return out

    def observation_one(
        self, state: tuple[float, float, float, float, float], lidar: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        """:meth:`observation` of one state in Python floats and its lidar ``(B,)``: ``(obs_dim,)``.

        Bitwise the same as ``observation(state[None], lidar[None])[0]`` (tested)."""
        n = lidar.shape[0]
        out = np.empty(self.obs_dim, dtype=np.float32)
        np.multiply(lidar, self._lidar_scale, out=out[:n], casting="same_kind")
        x, y, theta, v, gamma = state
        out[n:] = (
            (x - self._cx) * self._sx,
            (y - self._cy) * self._sy,
            ((theta + math.pi) % (2.0 * math.pi) - math.pi) * self._s_theta,
            v * self._s_speed,
            gamma * self._s_steer,
        )
        return out

    def decode_pose_one(self, vector: NDArray[np.float32]) -> tuple[float, float, float]:
        """:meth:`decode_poses` of one vector ``(obs_dim,)`` in Python floats (bitwise the same)."""
        n = self.config.lidar.n_beams
        x, y, theta = vector[n : n + 3].tolist()
        return (
            x / self._sx + self._cx,
            y / self._sy + self._cy,
            theta / self._s_theta + 0.0,
        )

    def speed_one(self, vector: NDArray[np.float32]) -> float:
        """The speed v in m/s of one vector ``(obs_dim,)`` (as :meth:`success` decodes it)."""
        return float(vector[self.config.lidar.n_beams + 3]) / self._s_speed

    def success_one(
        self,
        achieved: tuple[float, float, float],
        desired: tuple[float, float, float],
        speed: float | None = None,
    ) -> bool:
        """:meth:`success` of one pair of decoded poses (:meth:`decode_pose_one`), same result;
        ``speed`` is the achieved vector's :meth:`speed_one` (required with ``min_goal_speed``)."""
        task = self.config.task
        if task.min_goal_speed is not None:
            if speed is None:
                raise ValueError("success_one needs the achieved speed when min_goal_speed is set")
            if not abs(speed) > task.min_goal_speed:
                return False
        dx, dy = achieved[0] - desired[0], achieved[1] - desired[1]
        d2 = dx * dx + dy * dy
        # np.hypot decides (as success does); the squared distance settles all but a thin band
        if d2 > self._tol2_hi or (
            d2 >= self._tol2_lo and not np.hypot(dx, dy) <= task.goal_tolerance
        ):
            return False
        if task.heading_tolerance is None:
            return True
        dtheta = (achieved[2] - desired[2] + math.pi) % (2.0 * math.pi) - math.pi
        return abs(dtheta) <= task.heading_tolerance

    def decode_poses(self, vectors: ArrayLike) -> NDArray[np.float64]:
        """Rear-axle (x, y, θ) in m and rad from observation/goal vectors ``(..., obs_dim)``."""
        vec = np.asarray(vectors, dtype=np.float64)
        n = self.config.lidar.n_beams
        if vec.shape[-1] != self.obs_dim:
            raise ValueError(f"vectors must have {self.obs_dim} entries, got shape {vec.shape}")
        raw: NDArray[np.float64] = (
            vec[..., n : n + 3] / self._obs_scale[n : n + 3] + self._obs_offset[n : n + 3]
        )
        return raw

    def goal_vector(self, goal_poses: NDArray[np.float64]) -> NDArray[np.float32]:
        """Goal vectors ``(N, obs_dim)``: lidar at the goal pose and the goal state at rest."""
        state = np.concatenate([goal_poses[:, :3], np.zeros((goal_poses.shape[0], 2))], axis=1)
        return self.observation(state, self.sense(state).lidar)

    def goal_in_car_frame(self, vectors: ArrayLike, goals: ArrayLike) -> NDArray[np.float64]:
        """The goal's rear-axle position and heading relative to the car, ``(..., 3)``.

        (dx, dy) in m in the car's frame (x forward, y left) and dθ = wrap(θ_g − θ) in rad, from
        observation and goal vectors ``(..., obs_dim)``. Not part of the observation (which keeps
        the paper's layout); a learner can append it as a feature (small networks struggle to
        compare world-frame positions themselves).
        """
        a = self.decode_poses(vectors)
        g = self.decode_poses(goals)
        dx, dy = g[..., 0] - a[..., 0], g[..., 1] - a[..., 1]
        c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
        return np.stack(
            [c * dx + s * dy, -s * dx + c * dy, wrap_angle(g[..., 2] - a[..., 2])], axis=-1
        )

    def cost(self, vectors: ArrayLike) -> NDArray[np.float32]:
        """Cost c = 1{l_min ≤ r_safety} of state vectors ``(..., obs_dim)`` from their own lidar.

        The same rule as ``info["cost"]`` (clearance = min over beams of reading − own extent),
        computed from the float32 observation, so it needs no env and no info (a replay buffer
        can recompute it); at the threshold it can differ from ``info`` by float32 rounding.
        """
        vec = np.asarray(vectors, dtype=np.float64)
        if vec.shape[-1] != self.obs_dim:
            raise ValueError(f"vectors must have {self.obs_dim} entries, got shape {vec.shape}")
        n = self.config.lidar.n_beams
        readings = vec[..., :n] * self.config.lidar.max_range
        clearance = (readings - self.self_extent).min(axis=-1)
        out: NDArray[np.float32] = (clearance <= self.config.task.safety_radius).astype(np.float32)
        return out

    def success(self, achieved: ArrayLike, desired: ArrayLike) -> NDArray[np.bool_]:
        """Whether achieved vectors are within the goal tolerance of the desired ones (and move
        faster than ``min_goal_speed``, when it is set)."""
        a = self.decode_poses(achieved)
        d = self.decode_poses(desired)
        task = self.config.task
        ok = np.hypot(a[..., 0] - d[..., 0], a[..., 1] - d[..., 1]) <= task.goal_tolerance
        if task.heading_tolerance is not None:
            ok &= np.abs(wrap_angle(a[..., 2] - d[..., 2])) <= task.heading_tolerance
        if task.min_goal_speed is not None:
            n = self.config.lidar.n_beams
            speed = np.asarray(achieved, dtype=np.float64)[..., n + 3] / self._s_speed
            ok &= np.abs(speed) > task.min_goal_speed
        return np.asarray(ok)


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to [−π, π)."""
    return np.asarray((np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi, dtype=np.float64)
