"""Top-down episode pictures for every SafeNav env, drawn with matplotlib's Agg backend (no OpenGL).

One function, :func:`plot_episode`, draws a scene (world bounds, rectangular and circular
obstacles with their safety margins), a task (start, goal and its tolerance), a trajectory
(optionally with the robot's footprint along it) and optional subgoals with their spread (mean
xy and a scale rectangle, as in the paper's Fig. 9). It saves a PNG and/or returns the
matplotlib ``Figure``; :func:`figure_to_rgb` turns a figure into an ``(H, W, 3)`` uint8 image for
``render()``.

Conventions (shared by the POLAMP and MuJoCo halves):

* rectangles are rows ``(x, y, heading, width, length)``: centre in m, heading in rad (direction of
  the *length* axis, counter-clockwise from +x), full width and full length in m;
* circles are rows ``(x, y, radius)`` in m;
* poses are ``(x, y)`` or ``(x, y, heading)``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrow, Polygon, Rectangle
from numpy.typing import ArrayLike, NDArray

__all__ = ["figure_to_rgb", "plot_episode", "rectangle_corners"]

OBSTACLE_COLOR = "#3a5a9b"
MARGIN_COLOR = "#27c2d6"
START_COLOR = "#1f4fd1"
GOAL_COLOR = "#1e9e3a"
TRAJECTORY_CMAP = "viridis"
SUBGOAL_COLOR = "#f28e1c"
LIDAR_COLOR = "#f5a623"


def rectangle_corners(rectangles: ArrayLike) -> NDArray[np.float64]:
    """Corners ``(K, 4, 2)`` of rectangles given as rows ``(x, y, heading, width, length)``."""
    rect = np.asarray(rectangles, dtype=np.float64).reshape(-1, 5)
    x, y, heading, width, length = rect.T
    c, s = np.cos(heading), np.sin(heading)
    hl, hw = length / 2.0, width / 2.0
    # corner offsets in the rectangle frame: (±hl, ±hw), counter-clockwise
    sx = np.array([1.0, -1.0, -1.0, 1.0])
    sy = np.array([1.0, 1.0, -1.0, -1.0])
    dx = sx[None, :] * hl[:, None]
    dy = sy[None, :] * hw[:, None]
    cx = x[:, None] + c[:, None] * dx - s[:, None] * dy
    cy = y[:, None] + s[:, None] * dx + c[:, None] * dy
    return np.stack([cx, cy], axis=-1)


def _pose_array(pose: ArrayLike | None, name: str) -> NDArray[np.float64] | None:
    if pose is None:
        return None
    arr = np.asarray(pose, dtype=np.float64).reshape(-1)
    if arr.shape[0] not in (2, 3) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite (x, y) or (x, y, heading), got {arr.tolist()}")
    return arr


def _footprint(
    pose: NDArray[np.float64], footprint: tuple[float, float], offset: float
) -> NDArray[np.float64]:
    """Corners (4, 2) of a (length, width) robot body whose centre is ``offset`` ahead of pose."""
    heading = pose[2] if pose.shape[0] == 3 else 0.0
    cx = pose[0] + offset * np.cos(heading)
    cy = pose[1] + offset * np.sin(heading)
    rect = [cx, cy, heading, footprint[1], footprint[0]]
    corners: NDArray[np.float64] = rectangle_corners(rect)[0]
    return corners


def _draw_dashed_circle(
    ax: Axes,
    centre: NDArray[np.float64],
    radius: float,
    color: str,
    linewidth: float,
    zorder: int,
) -> None:
    """The dashed outline of the circle of ``radius`` around ``centre[:2]``."""
    ax.add_patch(
        Circle(
            (centre[0], centre[1]),
            radius,
            fill=False,
            linestyle="--",
            edgecolor=color,
            linewidth=linewidth,
            zorder=zorder,
        )
    )


def _draw_heading(
    ax: Axes, pose: NDArray[np.float64], arrow_length: float, color: str, zorder: int
) -> None:
    """An arrow ``arrow_length`` long from the pose ``(x, y, heading)`` along its heading."""
    ax.add_patch(
        FancyArrow(
            pose[0],
            pose[1],
            arrow_length * np.cos(pose[2]),
            arrow_length * np.sin(pose[2]),
            width=arrow_length * 0.08,
            head_width=arrow_length * 0.3,
            head_length=arrow_length * 0.3,
            length_includes_head=True,
            color=color,
            zorder=zorder,
        )
    )


def _draw_pose(
    ax: Axes,
    pose: NDArray[np.float64],
    color: str,
    footprint: tuple[float, float] | None,
    offset: float,
    robot_radius: float | None,
    label: str,
    arrow_length: float,
    fill_alpha: float,
) -> None:
    if footprint is not None:
        ax.add_patch(
            Polygon(
                _footprint(pose, footprint, offset),
                closed=True,
                facecolor=color,
                edgecolor=color,
                alpha=fill_alpha,
                label=label,
                zorder=4,
            )
        )
        label = ""
    elif robot_radius is not None:
        ax.add_patch(
            Circle(
                (pose[0], pose[1]),
                robot_radius,
                color=color,
                alpha=fill_alpha,
                label=label,
                zorder=4,
            )
        )
        label = ""
    if pose.shape[0] == 3:
        _draw_heading(ax, pose, arrow_length, "#d62728" if color == START_COLOR else color, 6)
    ax.plot(pose[0], pose[1], "o", color=color, markersize=4, label=label or None, zorder=6)


def plot_episode(
    *,
    bounds: Sequence[float],
    rectangles: ArrayLike | None = None,
    circles: ArrayLike | None = None,
    safety_margin: float = 0.0,
    start: ArrayLike | None = None,
    goal: ArrayLike | None = None,
    robot: ArrayLike | None = None,
    goal_tolerance: float | None = None,
    trajectory: ArrayLike | None = None,
    footprint: tuple[float, float] | None = None,
    footprint_offset: float = 0.0,
    footprint_every: int = 10,
    robot_radius: float | None = None,
    subgoals: ArrayLike | None = None,
    subgoal_scales: ArrayLike | None = None,
    lidar_origin: ArrayLike | None = None,
    lidar_endpoints: ArrayLike | None = None,
    title: str | None = None,
    path: str | os.PathLike[str] | None = None,
    ax: Axes | None = None,
    figsize: tuple[float, float] = (6.0, 6.0),
    dpi: int = 100,
    legend: bool = True,
) -> Figure:
    """Draw one episode top-down and return the figure (and save it as PNG when ``path`` is given).

    Args:
        bounds: world bounds ``(x_min, y_min, x_max, y_max)`` in m, drawn as a frame.
        rectangles: obstacle rows ``(x, y, heading, width, length)`` (m, rad); see the module doc.
        circles: obstacle (hazard) rows ``(x, y, radius)`` in m.
        safety_margin: r_safety in m; a dashed outline this far around every obstacle (0: none).
        start, goal: poses ``(x, y)`` or ``(x, y, heading)``; drawn with the footprint if given.
        robot: the robot's current pose (same form), drawn solid (for ``render()``).
        goal_tolerance: success radius around the goal in m (a dashed circle).
        trajectory: ``(T, 2)`` positions or ``(T, 3)`` poses; drawn as a line coloured by time.
        footprint: robot body ``(length, width)`` in m, drawn every ``footprint_every`` poses
            of a ``(T, 3)`` trajectory and at start and goal.
        footprint_offset: distance in m from the pose's reference point to the body centre along
            the heading (the POLAMP car's pose is its rear axle: offset = wheelbase / 2 + ...).
        robot_radius: for round robots: a disc of this radius at start and goal.
        subgoals: ``(K, 2)`` or ``(K, 3)`` subgoal means; arrows when a heading is given.
        subgoal_scales: ``(K, 2)`` spread of each subgoal's x and y (e.g. a Laplace scale or a std),
            drawn as a rectangle of half-extents ``scale`` around the mean.
        lidar_origin, lidar_endpoints: ``(2,)`` and ``(B, 2)``: rays drawn from the origin.
        title: axes title.
        path: where to save the PNG (parent folders must exist).
        ax: draw into these axes instead of a new figure.
        figsize, dpi: size of a new figure.
        legend: draw a legend.
    """
    b = np.asarray(bounds, dtype=np.float64).reshape(-1)
    if b.shape[0] != 4 or not np.all(np.isfinite(b)) or b[2] <= b[0] or b[3] <= b[1]:
        raise ValueError(f"bounds must be finite (x_min, y_min, x_max, y_max), got {b.tolist()}")
    if safety_margin < 0 or not np.isfinite(safety_margin):
        raise ValueError(f"safety_margin must be finite and >= 0, got {safety_margin}")
    if footprint_every < 1:
        raise ValueError(f"footprint_every must be >= 1, got {footprint_every}")

    if ax is None:
        fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
    else:
        parent = ax.get_figure()
        if not isinstance(parent, Figure):
            raise ValueError("ax must belong to a matplotlib Figure")
        fig = parent
    span = float(max(b[2] - b[0], b[3] - b[1]))
    arrow_length = 0.06 * span

    ax.add_patch(
        Rectangle(
            (b[0], b[1]), b[2] - b[0], b[3] - b[1], fill=False, edgecolor="black", linewidth=2.0
        )
    )

    if rectangles is not None:
        rect = np.asarray(rectangles, dtype=np.float64).reshape(-1, 5)
        corners = rectangle_corners(rect)
        ax.add_collection(
            PatchCollection(
                [Polygon(c, closed=True) for c in corners],
                facecolor=OBSTACLE_COLOR,
                edgecolor=OBSTACLE_COLOR,
                alpha=0.85,
                zorder=2,
            )
        )
        if safety_margin > 0 and len(rect) > 0:
            inflated = shapely.buffer(shapely.polygons(corners), safety_margin)
            for poly in inflated:
                xy = np.asarray(poly.exterior.coords)
                ax.plot(xy[:, 0], xy[:, 1], "--", color=MARGIN_COLOR, linewidth=0.8, zorder=2)
    if circles is not None:
        circ = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        ax.add_collection(
            PatchCollection(
                [Circle((c[0], c[1]), c[2]) for c in circ],
                facecolor=OBSTACLE_COLOR,
                edgecolor=OBSTACLE_COLOR,
                alpha=0.6,
                zorder=2,
            )
        )
        if safety_margin > 0:
            for c in circ:
                _draw_dashed_circle(ax, c, c[2] + safety_margin, MARGIN_COLOR, 0.8, 2)

    if lidar_endpoints is not None:
        if lidar_origin is None:
            raise ValueError("lidar_endpoints needs lidar_origin")
        origin = np.asarray(lidar_origin, dtype=np.float64).reshape(2)
        ends = np.asarray(lidar_endpoints, dtype=np.float64).reshape(-1, 2)
        segs = np.stack([np.broadcast_to(origin, ends.shape), ends], axis=1)
        ax.add_collection(LineCollection(list(segs), colors=LIDAR_COLOR, linewidths=0.6, zorder=3))

    if trajectory is not None:
        traj = np.asarray(trajectory, dtype=np.float64)
        if traj.ndim != 2 or traj.shape[1] not in (2, 3):
            raise ValueError(f"trajectory must have shape (T, 2) or (T, 3), got {traj.shape}")
        if len(traj) >= 2:
            segs = np.stack([traj[:-1, :2], traj[1:, :2]], axis=1)
            lines = LineCollection(list(segs), cmap=TRAJECTORY_CMAP, linewidths=2.0, zorder=5)
            lines.set_array(np.arange(len(segs), dtype=np.float64))
            ax.add_collection(lines)
        if footprint is not None and traj.shape[1] == 3:
            for pose in traj[::footprint_every]:
                ax.add_patch(
                    Polygon(
                        _footprint(pose, footprint, footprint_offset),
                        closed=True,
                        fill=False,
                        edgecolor="#555555",
                        linewidth=0.6,
                        zorder=4,
                    )
                )

    def draw_pose(pose: NDArray[np.float64], color: str, label: str, fill_alpha: float) -> None:
        _draw_pose(
            ax,
            pose,
            color,
            footprint,
            footprint_offset,
            robot_radius,
            label,
            arrow_length,
            fill_alpha,
        )

    start_pose = _pose_array(start, "start")
    goal_pose = _pose_array(goal, "goal")
    if goal_pose is not None:
        draw_pose(goal_pose, GOAL_COLOR, "goal", 0.35)
        if goal_tolerance is not None:
            _draw_dashed_circle(ax, goal_pose, goal_tolerance, GOAL_COLOR, 1.2, 6)
    if start_pose is not None:
        draw_pose(start_pose, START_COLOR, "start", 0.35)

    robot_pose = _pose_array(robot, "robot")
    if robot_pose is not None:
        draw_pose(robot_pose, START_COLOR, "robot", 0.9)

    if subgoals is not None:
        sg = np.asarray(subgoals, dtype=np.float64)
        sg = sg.reshape(-1, sg.shape[-1]) if sg.ndim > 0 else sg.reshape(1, -1)
        if sg.shape[1] not in (2, 3):
            raise ValueError(f"subgoals must have shape (K, 2) or (K, 3), got {sg.shape}")
        scales = None
        if subgoal_scales is not None:
            scales = np.asarray(subgoal_scales, dtype=np.float64).reshape(-1, 2)
            if len(scales) != len(sg):
                raise ValueError(f"{len(scales)} subgoal_scales for {len(sg)} subgoals")
        for k, mean in enumerate(sg):
            label = "subgoal" if k == 0 else None
            if scales is not None:
                sx, sy = scales[k]
                ax.add_patch(
                    Rectangle(
                        (mean[0] - sx, mean[1] - sy),
                        2 * sx,
                        2 * sy,
                        facecolor=SUBGOAL_COLOR,
                        edgecolor=SUBGOAL_COLOR,
                        alpha=0.3,
                        zorder=7,
                    )
                )
            if sg.shape[1] == 3:
                _draw_heading(ax, mean, arrow_length, SUBGOAL_COLOR, 8)
            ax.plot(mean[0], mean[1], "o", color=SUBGOAL_COLOR, markersize=4, label=label, zorder=8)

    pad = 0.02 * span
    ax.set_xlim(b[0] - pad, b[2] + pad)
    ax.set_ylim(b[1] - pad, b[3] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    if legend:
        handles, _labels = ax.get_legend_handles_labels()
        if handles:
            ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    fig.tight_layout()
    if path is not None:
        fig.savefig(os.fspath(path), dpi=dpi)
    return fig


def figure_to_rgb(fig: Figure) -> NDArray[np.uint8]:
    """Render ``fig`` with Agg and return its pixels as an ``(H, W, 3)`` uint8 array."""
    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(fig)
    canvas.draw()  # type: ignore[no-untyped-call]
    rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[no-untyped-call]
    return np.ascontiguousarray(rgba[..., :3])
