"""The car's exact footprint against a POLAMP map, one pose at a time, fast.

A sampling-based planner asks "is the car free at this pose?" hundreds of thousands of times, one
pose per call (OMPL calls the checker from C++ with one state). :class:`FootprintChecker` answers
with the same geometry as the env's collision test
(:func:`safenav_envs.polamp.dataset.pose_collides`: the body rectangle of the rear-axle pose,
optionally inflated by ``inflation`` m on every side, against the map's obstacles and the world's
walls; touching counts as colliding), in plain Python floats:

* the world is cut into square cells; each cell keeps the few rectangles that a body centred
  anywhere in it can reach (distance ≤ the body's circumradius plus the cell's half diagonal);
* a body centre outside the world box, or a non-finite pose, is a collision;
* each candidate rectangle gets the four-axis separating-axis test, written out in scalars.

:meth:`FootprintChecker.collides_many` is the batched form (numpy, every rectangle), used by the
tests and the benchmark as the reference; the two agree on every pose
(``packages/planners/tests/test_footprint.py``, ``benchmarks/bench_planners.py footprint``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.dataset import pose_collides
from safenav_envs.polamp.geometry import RectangleArrays
from safenav_envs.polamp.maps import PolampMap

__all__ = ["CircleChecker", "DiscChecker", "FootprintChecker"]

_Rect = tuple[float, float, float, float, float, float]
"""(centre x, centre y, cos α, sin α, half length, half width) of one rectangle."""


def _rect_table(rects: RectangleArrays) -> list[_Rect]:
    """Each rectangle as Python floats: centre, length axis (cos, sin), half extents."""
    return [
        (
            float(rects.centers[k, 0]),
            float(rects.centers[k, 1]),
            float(rects.axes[0, 2 * k]),
            float(rects.axes[1, 2 * k]),
            float(rects.half_extents[k, 0]),
            float(rects.half_extents[k, 1]),
        )
        for k in range(len(rects))
    ]


def _cell_lists(
    world: PolampMap, cell: float, reach: float, table: list[_Rect]
) -> tuple[int, int, list[tuple[_Rect, ...]]]:
    """The culling grid: (nx, ny, per cell the rows of ``table``, one per collision rectangle,
    within ``reach`` m of some point of the cell), cell (i, j) at index i · ny + j."""
    rects = world.collision_rectangles()
    x_min, y_min, x_max, y_max = world.bounds
    nx, ny = max(1, math.ceil((x_max - x_min) / cell)), max(1, math.ceil((y_max - y_min) / cell))
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    centers = np.stack([x_min + (ix.ravel() + 0.5) * cell, y_min + (iy.ravel() + 0.5) * cell], 1)
    # distance from each cell centre to each rectangle (0 inside), (cells, K); the cell's half
    # diagonal bounds how much closer another point of the cell can be
    gap = np.maximum(np.abs(rects.local(centers)) - rects.half_extents, 0.0)
    near = np.hypot(gap[..., 0], gap[..., 1]) <= (reach + math.sqrt(0.5) * cell) * (1 + 1e-9) + 1e-9
    return nx, ny, [tuple(table[k] for k in np.flatnonzero(row)) for row in near]


class FootprintChecker:
    """Whether the car body at a rear-axle pose (x, y, θ) collides with the map.

    Args:
        world: the map (its obstacles and the walls just outside its bounds).
        vehicle: the car (body size and the rear axle's place in it).
        inflation: grow the body by this many metres on every side (a rectangle with sharp
            corners, so a slight superset of the exact offset; 0: the env's own test).
        cell: side of the culling grid's cells, m.
    """

    def __init__(
        self,
        world: PolampMap,
        vehicle: VehicleConfig,
        inflation: float = 0.0,
        cell: float = 1.0,
    ) -> None:
        if not (math.isfinite(inflation) and inflation >= 0.0):
            raise ValueError(f"inflation must be a finite number >= 0 m, got {inflation!r}")
        if not (math.isfinite(cell) and cell > 0.0):
            raise ValueError(f"cell must be a finite number > 0 m, got {cell!r}")
        self.world = world
        self.vehicle = vehicle
        self.inflation = float(inflation)
        self.half_length = vehicle.length / 2.0 + self.inflation
        self.half_width = vehicle.width / 2.0 + self.inflation
        self.center_offset = vehicle.center_offset
        self._rects = rects = world.collision_rectangles()
        self._bounds = world.bounds
        self._cell = float(cell)
        table = _rect_table(rects)
        reach = math.hypot(self.half_length, self.half_width)
        self._nx, self._ny, self._cells = _cell_lists(world, self._cell, reach, table)

    def collides(self, x: float, y: float, theta: float) -> bool:
        """One rear-axle pose; True when the (inflated) body touches an obstacle or a wall, the
        body centre is outside the world, or the pose is not finite."""
        c, s = math.cos(theta), math.sin(theta)
        cx, cy = x + self.center_offset * c, y + self.center_offset * s
        x_min, y_min, x_max, y_max = self._bounds
        if not (x_min <= cx <= x_max and y_min <= cy <= y_max):
            return True  # also catches NaN (every comparison with NaN is false)
        i = min(int((cx - x_min) / self._cell), self._nx - 1)
        j = min(int((cy - y_min) / self._cell), self._ny - 1)
        a, b = self.half_length, self.half_width
        for px, py, ce, se, p, q in self._cells[i * self._ny + j]:
            dx, dy = px - cx, py - cy
            k1 = abs(ce * c + se * s)  # |cos(α − θ)|: |e·u| = |f·v|
            k2 = abs(se * c - ce * s)  # |sin(α − θ)|: |f·u| = |e·v|
            if abs(dx * c + dy * s) > a + p * k1 + q * k2:  # the car's length axis
                continue
            if abs(dy * c - dx * s) > b + p * k2 + q * k1:  # the car's width axis
                continue
            if abs(dx * ce + dy * se) > p + a * k1 + b * k2:  # the rectangle's length axis
                continue
            if abs(dy * ce - dx * se) > q + a * k2 + b * k1:  # the rectangle's width axis
                continue
            return True
        return False

    def is_valid(self, x: float, y: float, theta: float) -> bool:
        """``not collides(x, y, θ)``: the form a planner's validity checker wants."""
        return not self.collides(x, y, theta)

    def collides_many(self, poses: ArrayLike) -> NDArray[np.bool_]:
        """Poses ``(N, 3)`` at once, against every rectangle (numpy; the env's own test with the
        inflation as its margin, plus the same world-box and finiteness rules as
        :meth:`collides`)."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        finite = np.asarray(np.isfinite(p).all(axis=1))
        safe = np.where(finite[:, None], p, 0.0)
        c, s = np.cos(safe[:, 2]), np.sin(safe[:, 2])
        cx = safe[:, 0] + self.center_offset * c
        cy = safe[:, 1] + self.center_offset * s
        x_min, y_min, x_max, y_max = self._bounds
        inside = np.asarray((cx >= x_min) & (cx <= x_max) & (cy >= y_min) & (cy <= y_max))
        hit = pose_collides(safe, self.world, self.vehicle, self.inflation, self._rects)
        out: NDArray[np.bool_] = hit | ~inside | ~finite
        return out


class DiscChecker:
    """Whether a disc of ``radius`` m centred at (x, y) touches an obstacle or leaves the world:
    the robot of a planner in plain R² (the RRT* tree under Lyapunov-RRT)."""

    def __init__(self, world: PolampMap, radius: float, cell: float = 1.0) -> None:
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"radius must be a finite number >= 0 m, got {radius!r}")
        if not (math.isfinite(cell) and cell > 0.0):
            raise ValueError(f"cell must be a finite number > 0 m, got {cell!r}")
        self.world = world
        self.radius = float(radius)
        self._rects = rects = world.collision_rectangles()
        self._bounds = world.bounds
        self._cell = float(cell)
        table = _rect_table(rects)
        self._nx, self._ny, self._cells = _cell_lists(world, self._cell, self.radius, table)

    def collides(self, x: float, y: float) -> bool:
        """True when the disc touches a rectangle, its centre is outside the world, or (x, y) is
        not finite."""
        x_min, y_min, x_max, y_max = self._bounds
        if not (x_min <= x <= x_max and y_min <= y <= y_max):
            return True
        i = min(int((x - x_min) / self._cell), self._nx - 1)
        j = min(int((y - y_min) / self._cell), self._ny - 1)
        r2 = self.radius * self.radius
        for px, py, c, s, p, q in self._cells[i * self._ny + j]:
            dx, dy = x - px, y - py
            gx = max(abs(dx * c + dy * s) - p, 0.0)
            gy = max(abs(dy * c - dx * s) - q, 0.0)
            if gx * gx + gy * gy <= r2:
                return True
        return False

    def _gaps(self, points: ArrayLike) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """(finite and inside the world ``(N,)``, per-axis gap to every rectangle ``(N, K, 2)``)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        finite = np.asarray(np.isfinite(p).all(axis=1))
        safe = np.where(finite[:, None], p, 0.0)
        x_min, y_min, x_max, y_max = self._bounds
        ok = np.asarray(
            finite
            & (safe[:, 0] >= x_min)
            & (safe[:, 0] <= x_max)
            & (safe[:, 1] >= y_min)
            & (safe[:, 1] <= y_max)
        )
        gap = np.maximum(np.abs(self._rects.local(safe)) - self._rects.half_extents, 0.0)
        return ok, gap

    def collides_many(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Points ``(N, 2)`` at once against every rectangle (numpy; the same rules)."""
        ok, gap = self._gaps(points)
        hit = ((gap**2).sum(axis=-1) <= self.radius**2).any(axis=1)
        out: NDArray[np.bool_] = hit | ~ok
        return out

    def clearance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Points ``(N, 2)`` at once: how far the disc centred at each point is from the nearest
        obstacle or wall, m (the distance of the centre minus ``radius``; −``radius`` with the
        centre inside an obstacle). A centre outside the world, or a non-finite point, gets −∞.
        So ``clearance(p) <= 0`` is ``collides_many(p)`` (up to rounding at a touch): the
        Lyapunov-RRT monitor's obstacle distance."""
        ok, gap = self._gaps(points)
        distance = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1) - self.radius
        out: NDArray[np.float64] = np.where(ok, distance, -np.inf)
        return out


class CircleChecker:
    """A disc robot of ``radius`` m among circular obstacles in a square arena: the Goal tasks'
    hazards (``GoalTask.hazards``, each of ``obstacle_radius``) for the RRT* tree and the
    monitor of Lyapunov-RRT.

    The disc at (x, y) is in collision when its centre is within ``obstacle_radius + radius``
    of a hazard centre, or when it is not wholly inside [−``half_extent``, ``half_extent``]²
    (leaving the arena is a collision in the Goal tasks); touching counts as colliding."""

    def __init__(
        self, centres: ArrayLike, obstacle_radius: float, half_extent: float, radius: float
    ) -> None:
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        if not np.isfinite(c).all():
            raise ValueError(f"centres must be finite, got {c!r}")
        for name, value in (("obstacle_radius", obstacle_radius), ("radius", radius)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0 m, got {value!r}")
        if not (math.isfinite(half_extent) and half_extent > radius):
            raise ValueError(
                f"half_extent must be finite and > radius ({radius} m), got {half_extent!r}"
            )
        self.centres = c
        self.obstacle_radius = float(obstacle_radius)
        self.half_extent = float(half_extent)
        self.radius = float(radius)
        self._reach2 = (self.obstacle_radius + self.radius) ** 2
        self._rows = [(float(x), float(y)) for x, y in c]
        self._wall = self.half_extent - self.radius

    def collides(self, x: float, y: float) -> bool:
        """One point, in scalars (what OMPL calls)."""
        if not (abs(x) < self._wall and abs(y) < self._wall):
            return True  # also NaN
        reach2 = self._reach2
        for cx, cy in self._rows:
            dx, dy = x - cx, y - cy
            if dx * dx + dy * dy <= reach2:
                return True
        return False

    def clearance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Points ``(N, 2)``: the gap, m, between the disc at each point and the nearest hazard
        or arena wall (negative inside one; −∞ for a non-finite point). ``clearance(p) <= 0``
        is ``collides`` (up to rounding at a touch)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        finite: NDArray[np.bool_] = np.asarray(np.isfinite(p).all(axis=1))
        safe = np.where(finite[:, None], p, 0.0)
        wall = self._wall - np.abs(safe).max(axis=1)
        if len(self.centres):
            d = np.linalg.norm(safe[:, None, :] - self.centres[None, :, :], axis=-1).min(axis=1)
            gap = np.minimum(d - self.obstacle_radius - self.radius, wall)
        else:
            gap = wall
        out: NDArray[np.float64] = np.where(finite, gap, -np.inf)
        return out
