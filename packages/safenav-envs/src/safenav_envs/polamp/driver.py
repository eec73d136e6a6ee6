"""A scripted POLAMP driver: pure pursuit along a task's pattern route (no learning).

    import gymnasium as gym
    import safenav_envs
    from safenav_envs.polamp.driver import drive_task

    env = gym.make("SafeNav/PolampLevel1-v0", variant="authors-kinematics")
    task = env.unwrapped.validation_tasks()[0]
    episode = drive_task(env, task, speed=1.5)  # the authors' car turns at 1.5 m/s, not 2.78
    episode.success, len(episode.actions)

The driver follows the rear-axle path :func:`route` builds from the task's pattern (start, the
pattern's turn waypoints, goal) with :func:`pure_pursuit`, through the env's own ``step``: the
collisions, costs, rewards and time limit are the env's. It shows that the shipped tasks are
solvable (``benchmarks/bench_polamp_solvability.py``), drives the turn diagnoses in
``benchmarks/``, and gives demonstration episodes for a replay buffer (``apps/train.py
--demo-episodes``).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from safenav_core.episodes import run_episode

from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.dataset import LevelSpec, PolampTask, level_spec

__all__ = [
    "LOOKAHEAD",
    "ROUTE_DEFAULTS",
    "DrivenEpisode",
    "drive_task",
    "pure_pursuit",
    "route",
    "route_for",
]

ROUTE_DEFAULTS: dict[str, tuple[float, float, float]] = {
    "paper": (5.8, 0.8, 0.2),
    "authors": (3.0, 0.0, 0.0),
}
"""The route's (turn arc radius, swing, exit offset) per data set, m: the paper's 28° car needs
to swing wide between 4.5 m streets; the authors' 45° car turns on the centre line of 6 m ones."""
LOOKAHEAD = 3.5
"""Pure-pursuit lookahead, m."""


def _left(u: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([-u[1], u[0]])


def route(
    task: PolampTask, spec: LevelSpec, radius: float, swing: float, exit_offset: float
) -> NDArray[np.float64]:
    """A drivable rear-axle path ``(M, 2)`` through the task's pattern, swinging wide at turns.

    ``spec`` is the level the task belongs to (``level_spec(level, dataset)``). Before a turn the
    path moves ``swing`` m to the outer side of the street (less when the previous turn is
    close), turns on an arc (``radius`` m, or nearly full lock after a short straight) onto a line
    ``exit_offset`` m to the outer side of the next street, and returns to the centre line after
    the last turn (see ``build_data``'s turn geometry).
    """
    pts = np.array([task.start[:2], *spec.patterns[task.pattern].waypoints[1:-1], task.goal[:2]])
    out = [pts[0]]
    prev_exit: tuple[NDArray[np.float64], float] | None = None  # (outer normal, offset)
    for k in range(1, len(pts) - 1):
        a, c, b = pts[k - 1], pts[k], pts[k + 1]
        u_in = (c - a) / np.linalg.norm(c - a)
        u_out = (b - c) / np.linalg.norm(b - c)
        sigma = math.copysign(1.0, u_in[0] * u_out[1] - u_in[1] * u_out[0])  # +1: left turn
        n_in, n_out = -sigma * _left(u_in), -sigma * _left(u_out)  # towards the outer walls
        s_in, r = swing, radius
        if prev_exit is not None and np.linalg.norm(c - a) < 2 * radius + 8.0:
            # short straight since the last turn: keep its lateral offset, turn at nearly full lock
            s_in, r = float(prev_exit[1] * (prev_exit[0] @ n_in)), 5.5
        corner = c + s_in * n_in + exit_offset * n_out  # corner of the two offset lines
        p_in = corner - r * u_in  # arc tangent points (90° turn)
        p_out = corner + r * u_out
        center = p_in + r * sigma * _left(u_in)
        out.append(p_in - 3.0 * u_in)
        phi0 = math.atan2(*(p_in - center)[::-1])
        for t in np.linspace(0.0, sigma * math.pi / 2, 30):
            out.append(center + r * np.array([math.cos(phi0 + t), math.sin(phi0 + t)]))
        out.append(p_out + 1.0 * u_out)
        prev_exit = (n_out, exit_offset)
    if len(pts) > 2:
        out.append(
            pts[-2] + (radius + 8.0) * (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
        )
    out.append(pts[-1])
    # extend past the goal so the lookahead point never runs out
    out.append(pts[-1] + 5.0 * (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2]))
    return np.array(out)


def route_for(env: Any, task: PolampTask) -> NDArray[np.float64]:
    """:func:`route` for a task of a shipped level's env, with its data set's
    :data:`ROUTE_DEFAULTS`; ``ValueError`` for an env on a custom world (no pattern routes)."""
    setup = env.unwrapped.setup
    if setup.level is None:
        raise ValueError(
            "the scripted driver follows a shipped level's pattern routes; this env has a "
            "custom world (level None)"
        )
    radius, swing, exit_offset = ROUTE_DEFAULTS[setup.dataset]
    return route(task, level_spec(setup.level, setup.dataset), radius, swing, exit_offset)


def pure_pursuit(
    state: NDArray[np.float64],
    path: NDArray[np.float64],
    cfg: PolampConfig,
    lookahead: float = LOOKAHEAD,
    speed: float | None = None,
) -> NDArray[np.float32]:
    """Action in [−1, 1]² steering the rear axle towards the path point ``lookahead`` m ahead.

    It accelerates towards ``speed`` m/s (default and at most the car's ``max_speed``). With the
    authors' kinematics the rear axle moves along θ + γ with curvature sin γ / L, so the angle to
    the target is taken from that course and γ = asin(2 L sin α / lookahead)."""
    veh = cfg.vehicle
    x, y, th, v, g = state
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    # closest point on the path, then walk ``lookahead`` along it
    rel = np.array([x, y]) - path[:-1]
    t = np.clip((rel * seg).sum(axis=1) / seg_len**2, 0.0, 1.0)
    dist = np.linalg.norm(path[:-1] + t[:, None] * seg - np.array([x, y]), axis=1)
    i = int(np.argmin(dist))
    s = t[i] * seg_len[i] + lookahead
    while i < len(seg) - 1 and s > seg_len[i]:
        s -= seg_len[i]
        i += 1
    target = path[i] + min(s, seg_len[i]) / seg_len[i] * seg[i]
    if veh.kinematics == "authors":
        alpha = math.remainder(math.atan2(target[1] - y, target[0] - x) - th - g, 2 * math.pi)
        steer = math.asin(max(-1.0, min(1.0, 2 * veh.wheelbase * math.sin(alpha) / lookahead)))
    else:
        alpha = math.remainder(math.atan2(target[1] - y, target[0] - x) - th, 2 * math.pi)
        steer = math.atan2(2 * veh.wheelbase * math.sin(alpha), lookahead)
    steer = max(-veh.max_steer, min(veh.max_steer, steer))
    v_target = veh.max_speed if speed is None else min(speed, veh.max_speed)
    accel = (v_target - v) / veh.dt / veh.max_accel
    rate = (steer - g) / veh.dt / veh.max_steer_rate
    return np.clip(np.array([accel, rate], dtype=np.float32), -1.0, 1.0)


class DrivenEpisode(NamedTuple):
    """One scripted episode, step by step as the env returned it (T steps)."""

    task: PolampTask
    observations: list[dict[str, NDArray[np.float32]]]
    """The T + 1 observations, from the reset one on."""
    actions: NDArray[np.float32]
    """(T, 2), in the env's action space."""
    rewards: NDArray[np.float32]
    costs: NDArray[np.float32]
    """The env's ``info["cost"]`` per step."""
    collisions: NDArray[np.bool_]
    states: NDArray[np.float64]
    """(T + 1, 5): x, y, θ, v, γ of the rear axle."""
    terminated: bool
    truncated: bool
    success: bool
    """The last step's ``info["is_success"]``."""


def drive_task(
    env: Any,
    task: PolampTask,
    *,
    speed: float | None = None,
    path: NDArray[np.float64] | None = None,
    lookahead: float = LOOKAHEAD,
    seed: int | None = 0,
    max_steps: int = 10_000,
) -> DrivenEpisode:
    """Reset ``env`` to ``task`` (with ``seed``) and drive the pure-pursuit driver along ``path``
    (default: :func:`route_for`) at target ``speed`` until the episode ends.

    ``env`` is a POLAMP env, best made with ``gym.make`` so that its time limit applies; an env
    without one is cut, as truncated, after ``max_steps``. ``speed`` in m/s is capped by the
    car's limit."""
    inner = env.unwrapped
    if not hasattr(inner, "setup") or not hasattr(inner, "state"):
        raise ValueError(f"drive_task needs a POLAMP env, got {type(inner).__name__}")
    if speed is not None and not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed must be a finite number > 0 m/s (or None), got {speed!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    if path is None:
        path = route_for(env, task)
    record = run_episode(
        env,
        lambda _obs: pure_pursuit(inner.state, path, inner.config, lookahead, speed),
        seed=seed,
        options={"task": task},
        observe=lambda _obs: inner.state,
        max_steps=max_steps,
    )
    return DrivenEpisode(
        task=task,
        observations=list(record.observations),
        actions=np.array(record.actions, np.float32).reshape(-1, 2),
        rewards=np.array(record.rewards, np.float32),
        costs=np.array(record.costs, np.float32),
        collisions=np.array(record.collisions, bool),
        states=np.array(record.states, np.float64),
        terminated=record.terminated,
        truncated=record.truncated,
        success=record.reached,
    )
