"""POLAMP pictures: the map, the car, its lidar and safety margin, the goal, a trajectory.

:func:`plot_polamp` is :func:`safenav_envs.plotting.plot_episode` with the POLAMP car's footprint
(drawn from its rear-axle pose), the lidar rays and the goal tolerance filled in; ``render()``
uses it, and it makes the paper's Fig. 6 (dataset patterns) and Fig. 9 (trajectories with
subgoals) pictures.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from safenav_envs.plotting import plot_episode
from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.dataset import PolampTask
from safenav_envs.polamp.maps import PolampMap

__all__ = ["plot_polamp"]


def plot_polamp(
    world: PolampMap,
    config: PolampConfig | None = None,
    *,
    task: PolampTask | None = None,
    trajectory: ArrayLike | None = None,
    robot: ArrayLike | None = None,
    lidar: ArrayLike | None = None,
    subgoals: ArrayLike | None = None,
    subgoal_scales: ArrayLike | None = None,
    footprint_every: int = 10,
    title: str | None = None,
    path: str | os.PathLike[str] | None = None,
    ax: Axes | None = None,
    figsize: tuple[float, float] = (6.0, 6.0),
    dpi: int = 100,
) -> Figure:
    """Draw a POLAMP scene/episode; returns the figure and saves a PNG when ``path`` is given.

    Args:
        world: the map.
        config: car, lidar and task rules (default ``PolampConfig()``): footprint, margin
            (r_safety) and goal tolerance.
        task: start and goal poses to draw.
        trajectory: ``(T, 3)`` rear-axle poses (x, y, θ) or ``(T, ≥5)`` states.
        robot: current rear-axle pose (x, y, θ), drawn solid (render).
        lidar: ``(B,)`` readings in m at ``robot``, drawn as rays from the body centre.
        subgoals: ``(K, 2)`` or ``(K, 3)`` subgoal means (x, y[, θ]) in m.
        subgoal_scales: ``(K, 2)`` spread of the subgoals' x and y in m.
    """
    config = config if config is not None else PolampConfig()
    veh = config.vehicle
    traj = None
    if trajectory is not None:
        traj = np.asarray(trajectory, dtype=np.float64)
        if traj.ndim != 2 or traj.shape[1] < 2:
            raise ValueError(f"trajectory must have shape (T, 3) or (T, 5), got {traj.shape}")
        traj = traj[:, :3] if traj.shape[1] >= 3 else traj
    origin = ends = None
    if lidar is not None:
        if robot is None:
            raise ValueError("lidar needs the robot pose")
        pose = np.asarray(robot, dtype=np.float64).reshape(-1)
        readings = np.asarray(lidar, dtype=np.float64).reshape(-1)
        origin = pose[:2] + veh.center_offset * np.array([np.cos(pose[2]), np.sin(pose[2])])
        angles = pose[2] + 2.0 * np.pi * np.arange(readings.shape[0]) / readings.shape[0]
        ends = origin + readings[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return plot_episode(
        bounds=world.bounds,
        rectangles=world.obstacles,
        safety_margin=config.task.safety_radius,
        start=task.start if task is not None else None,
        goal=task.goal if task is not None else None,
        goal_tolerance=config.task.goal_tolerance if task is not None else None,
        trajectory=traj,
        footprint=(veh.length, veh.width),
        footprint_offset=veh.center_offset,
        footprint_every=footprint_every,
        robot=robot,
        subgoals=subgoals,
        subgoal_scales=subgoal_scales,
        lidar_origin=origin,
        lidar_endpoints=ends,
        title=title,
        path=path,
        ax=ax,
        figsize=figsize,
        dpi=dpi,
    )
