"""Vectorized geometry of the POLAMP hot path: lidar (slab method) and rectangle collisions (SAT).

Everything works on whole batches at once: N cars × B beams × K rectangles in one set of numpy
operations (a few small matrix products and elementwise ops), with no Python loop over cars,
beams or obstacles. Shapely is only used to build and validate maps and as the test oracle.

The world boundary is represented by four thick *wall* rectangles just outside the world box
(:func:`wall_rectangles`), so the lidar sees it with the same slab test and "leaving the world"
is a collision with a wall: for a body whose centre is inside the world, intersecting a wall is
the same as not being inside the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "RectangleArrays",
    "beam_self_extent",
    "lidar_scan",
    "rectangles_collide",
    "wall_rectangles",
]

_TINY = 1e-12  # replaces exact zeros of ray-direction components (avoids 0/0 in the slab test)


@dataclass(frozen=True)
class RectangleArrays:
    """K rectangles as the arrays the lidar and the collision check consume (all float64)."""

    centers: NDArray[np.float64]
    """(K, 2) centres, m."""
    half_extents: NDArray[np.float64]
    """(K, 2) half length (along the heading) and half width, m."""
    axes: NDArray[np.float64]
    """(2, 2K) unit axes as columns: column 2k is rectangle k's length axis, 2k+1 its width axis.
    ``p @ axes`` gives every point's coordinates along every rectangle's axes in one product."""
    center_proj: NDArray[np.float64]
    """(K, 2) each centre's coordinates along its own axes (so local = p @ axes − center_proj)."""

    @classmethod
    def from_rows(cls, rows: ArrayLike) -> RectangleArrays:
        """Build from rows ``(x, y, heading, width, length)`` (the map format's fields)."""
        r = np.asarray(rows, dtype=np.float64).reshape(-1, 5)
        c, s = np.cos(r[:, 2]), np.sin(r[:, 2])
        k = r.shape[0]
        axes = np.empty((2, 2 * k))
        axes[0, 0::2], axes[1, 0::2] = c, s  # length axis (cos, sin)
        axes[0, 1::2], axes[1, 1::2] = -s, c  # width axis (−sin, cos)
        centers = np.ascontiguousarray(r[:, :2])
        center_proj = np.stack(
            [centers[:, 0] * c + centers[:, 1] * s, -centers[:, 0] * s + centers[:, 1] * c], axis=1
        )
        return cls(
            centers=centers,
            half_extents=np.ascontiguousarray(np.stack([r[:, 4] / 2.0, r[:, 3] / 2.0], axis=1)),
            axes=axes,
            center_proj=center_proj,
        )

    def __len__(self) -> int:
        return int(self.centers.shape[0])

    def local(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Coordinates of points ``(..., 2)`` in every rectangle's frame: ``(..., K, 2)``."""
        k = len(self)
        proj = (points @ self.axes).reshape(*points.shape[:-1], k, 2)
        out: NDArray[np.float64] = proj - self.center_proj
        return out


def wall_rectangles(
    bounds: tuple[float, float, float, float], thickness: float
) -> NDArray[np.float64]:
    """Four rows ``(x, y, heading, width, length)`` of walls of ``thickness`` m around the box."""
    x_min, y_min, x_max, y_max = bounds
    w, h, t = x_max - x_min, y_max - y_min, thickness
    cx, cy = (x_min + x_max) / 2.0, (y_min + y_max) / 2.0
    return np.array(
        [
            [x_min - t / 2, cy, 0.0, h + 2 * t, t],  # left
            [x_max + t / 2, cy, 0.0, h + 2 * t, t],  # right
            [cx, y_min - t / 2, 0.0, t, w],  # bottom
            [cx, y_max + t / 2, 0.0, t, w],  # top
        ]
    )


def lidar_scan(
    origins: NDArray[np.float64],
    directions: NDArray[np.float64],
    rects: RectangleArrays,
    max_range: float,
    *,
    cull: bool | None = None,
) -> NDArray[np.float64]:
    """Exact distance along each ray to the first rectangle, capped at ``max_range``.

    Args:
        origins: ``(N, 2)`` ray origins (one per car), m.
        directions: ``(N, B, 2)`` unit ray directions in the world frame.
        rects: the K rectangles (obstacles and walls).
        max_range: lidar range, m.
        cull: first keep, per car, only the rectangles within ``max_range`` of its origin (the
            rays of a car are then tested against a padded ``(N, K')`` selection, K' = the largest
            count over the cars). Same result, less work for large batches; default: on when
            N · K ≥ 256.

    Returns:
        ``(N, B)`` distances in ``[0, max_range]``; 0 when the origin is inside a rectangle.

    Slab method in every rectangle's frame: with o' = Rᵀ(o − c) and d' = Rᵀd, the ray is inside
    the rectangle for t in [max_i min(t1_i, t2_i), min_i max(t1_i, t2_i)], t1,2 = (∓h_i − o'_i)/d'_i.
    """
    n, b = directions.shape[:2]
    k = len(rects)
    if k == 0:
        return np.full((n, b), float(max_range))
    local_o = rects.local(origins)  # (N, K, 2)
    half = rects.half_extents  # (K, 2)
    if cull is None:
        cull = n * k >= 256
    valid = None
    if cull:
        gap = np.maximum(np.abs(local_o) - half, 0.0)
        near = gap[..., 0] ** 2 + gap[..., 1] ** 2 <= max_range**2  # (N, K)
        k_sel = int(near.sum(axis=1).max())
        if k_sel == 0:
            return np.full((n, b), float(max_range))
        order = np.argsort(~near, axis=1, kind="stable")[:, :k_sel]  # relevant ones first
        valid = np.take_along_axis(near, order, axis=1)[:, None, :]  # (N, 1, K')
        local_o = np.take_along_axis(local_o, order[:, :, None], axis=1)
        half = half[order]  # (N, K', 2)
        axes = rects.axes.reshape(2, k, 2)[:, order, :]  # (2, N, K', 2)
        axes = axes.transpose(1, 0, 2, 3).reshape(n, 2, 2 * k_sel)
        local_d = (directions @ axes).reshape(n, b, k_sel, 2)  # (N, B, K', 2)
        half = half[:, None, :, :]
    else:
        local_d = (directions @ rects.axes).reshape(n, b, k, 2)  # (N, B, K, 2)
    local_o = local_o[:, None, :, :]  # (N, 1, K, 2)
    local_d[np.abs(local_d) < _TINY] = _TINY
    inv = 1.0 / local_d
    # slab entry/exit parameters; the numerators are small (N, 1, K, 2) arrays
    t1 = (-half - local_o) * inv
    t2 = (half - local_o) * inv
    lo = np.minimum(t1, t2)
    hi = np.maximum(t1, t2, out=t1)
    # reductions over the length-2 axis as elementwise ops (numpy's reduce is slow on tiny axes)
    t_near = np.maximum(lo[..., 0], lo[..., 1])
    t_far = np.minimum(hi[..., 0], hi[..., 1])
    hit = (t_far >= t_near) & (t_far >= 0.0)
    if valid is not None:
        hit &= valid
    t_hit = np.where(hit, t_near, np.inf)
    out: NDArray[np.float64] = np.minimum(np.maximum(t_hit.min(axis=2), 0.0), max_range)
    return out


def beam_self_extent(
    beam_angles: NDArray[np.float64], half_length: float, half_width: float
) -> NDArray[np.float64]:
    """Distance from the body centre to the car's own boundary along each beam, ``(B,)`` m.

    For a beam at angle φ to the heading: min(h_l / |cos φ|, h_w / |sin φ|). Subtracting it from a
    reading gives the beam's clearance between the car's body and the obstacle (paper: l_min).
    """
    c = np.abs(np.cos(beam_angles))
    s = np.abs(np.sin(beam_angles))
    along = np.where(c > _TINY, half_length / np.maximum(c, _TINY), np.inf)
    across = np.where(s > _TINY, half_width / np.maximum(s, _TINY), np.inf)
    out: NDArray[np.float64] = np.minimum(along, across)
    return out


def rectangles_collide(
    centers: NDArray[np.float64],
    cos: NDArray[np.float64],
    sin: NDArray[np.float64],
    half_extents: NDArray[np.float64],
    rects: RectangleArrays,
) -> NDArray[np.bool_]:
    """Whether each of N car rectangles intersects any of the K rectangles.

    Args:
        centers: ``(N, 2)`` body centres, m.
        cos, sin: ``(N,)`` cos/sin of the body headings.
        half_extents: ``(2,)`` half length and half width of the bodies, m.
        rects: K rectangles (obstacles and walls).

    Returns:
        ``(N,)`` bool. Separating-axis test on the 4 candidate axes (2 per rectangle): the
        rectangles are apart iff on some axis |Δc · axis| > r_car(axis) + r_obstacle(axis).
        Touching rectangles count as colliding, like shapely's ``intersects``.
    """
    n = centers.shape[0]
    k = len(rects)
    if k == 0:
        return np.zeros(n, dtype=bool)
    car_axes = np.empty((n, 2, 2))  # rows: length axis, width axis
    car_axes[:, 0, 0], car_axes[:, 0, 1] = cos, sin
    car_axes[:, 1, 0], car_axes[:, 1, 1] = -sin, cos
    # |cos| between car axis i and rectangle axis j: (N, 2, K, 2)
    cross = np.abs(car_axes @ rects.axes).reshape(n, 2, k, 2)
    # separation along the rectangles' axes: car centre in their frames vs their half extents
    dist_obs = np.abs(rects.local(centers))  # (N, K, 2)
    reach_car = cross[:, 0] * half_extents[0] + cross[:, 1] * half_extents[1]  # (N, K, 2)
    gap_obs = dist_obs > rects.half_extents + reach_car
    sep_obs = gap_obs[..., 0] | gap_obs[..., 1]
    # separation along the car's axes: rectangle centres in the car frames
    rel = rects.centers[None, :, :] - centers[:, None, :]  # (N, K, 2)
    dist_car = np.abs(rel @ car_axes.transpose(0, 2, 1))  # (N, K, 2)
    h_obs = rects.half_extents
    reach_obs = cross[..., 0] * h_obs[:, 0] + cross[..., 1] * h_obs[:, 1]  # (N, 2, K)
    sep_car = (dist_car[..., 0] > half_extents[0] + reach_obs[:, 0]) | (
        dist_car[..., 1] > half_extents[1] + reach_obs[:, 1]
    )
    return np.asarray((~(sep_obs | sep_car)).any(axis=1))
