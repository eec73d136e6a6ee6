"""Vectorized geometry of the POLAMP hot path: lidar (slab method) and rectangle collisions (SAT).

Everything works on whole batches at once, with no Python loop over cars, beams or obstacles.
Shapely is only used to build and validate maps and as the test oracle.

The world boundary is represented by four thick *wall* rectangles just outside the world box
(:func:`wall_rectangles`), so the lidar sees it with the same slab test and "leaving the world"
is a collision with a wall: for a body whose centre is inside the world, intersecting a wall is
the same as not being inside the world.

:class:`CarScene` is the simulator's hot path: the slab test and the separating-axis test for one
fixed beam pattern and car body, with per-map tables precomputed so that a step costs about two
dozen elementwise numpy operations (no matrix products), for one car
(:meth:`CarScene.sense_one`, Python scalars in) or N cars (:meth:`CarScene.sense`) with bitwise
the same numbers. :func:`lidar_scan` and :func:`rectangles_collide` are the general forms (any
rays, any body size; a few small matrix products), used by the dataset tools and the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CarScene",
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


class _Tables:
    """Some of the rectangles as the arrays :meth:`CarScene.sense_one` consumes (see there).

    The first ``n_collide`` rectangles are those the body can touch, the rest can only be seen."""

    __slots__ = (
        "ax2",
        "ay2",
        "buf",
        "d",
        "half",
        "n_collide",
        "n_rects",
        "p",
        "q",
        "tc",
        "tmp",
        "ts",
        "w",
    )

    def __init__(self, scene: CarScene, idx: NDArray[np.intp], n_collide: int) -> None:
        def sel(a: NDArray[np.float64], cols: NDArray[np.intp] = idx) -> NDArray[np.float64]:
            return np.ascontiguousarray(a[..., cols] if a.ndim < 3 else a[:, :, cols])

        m = idx[:n_collide]
        self.w, self.ax2, self.ay2 = sel(scene.w), sel(scene.ax2), sel(scene.ay2)
        self.half = sel(scene.half, m)
        self.n_rects = int(idx.shape[0])
        self.n_collide = n_collide
        # everything linear in (cos θ, sin θ) in one flat table pair: c·tc + s·ts is computed
        # into ``buf``, of which d, q, p are views
        parts_c = (scene.g_cos[:, idx], sel(scene.reach_c, m), sel(scene.ax, m))
        parts_s = (scene.g_sin[:, idx], sel(scene.reach_s, m), sel(scene.ay, m))
        self.tc = np.concatenate([x.ravel() for x in parts_c])
        self.ts = np.concatenate([x.ravel() for x in parts_s])
        self.buf = np.empty_like(self.tc)
        self.tmp = np.empty_like(self.tc)
        views = []
        start = 0
        for x in parts_c:
            views.append(self.buf[start : start + x.size].reshape(x.shape))
            start += x.size
        self.d, self.q, self.p = views


class CarScene:
    """Lidar and collision of a car of fixed size with a fixed beam pattern on one set of rectangles.

    Per-map tables are precomputed once; every quantity is computed with elementwise operations
    only, one formula for one car and for N cars, so :meth:`sense_one` and :meth:`sense` give
    bitwise the same readings and flags (tested).

    Layout: rectangles K and beams B come last, leading axes of 2 are (x, y) components in a
    rectangle's frame or the two ends of a slab; (N cars) sit just before K. For a body centre
    ``(cx, cy)`` and heading ``(c, s)`` = (cos θ, sin θ), with o the body centre in a rectangle's
    frame and h its half extents:

    * ``a = w − cx·ax2 − cy·ay2 = (−h − o, h − o)``, ``(2, 2, [N,] K)``;
    * ``d = c·g_cos + s·g_sin``: every beam's direction in every rectangle's frame,
      ``(2, [N,] K, B)``, from the tables (cos, sin)(φ_b − α_k) (φ_b beam angle, α_k the
      rectangle's heading);
    * lidar: slab method on ``a / d``, first entry ≥ 0 over the rectangles, capped at max_range;
    * collision: separating axes, first the two axes of each rectangle — the body reaches
      ``r = hl·|C| + hw·|S|`` (resp. ``hl·|S| + hw·|C|``) along them, (C, S) the heading in the
      rectangle's frame, computed as ``max(|c·reach_c + s·reach_s|)`` over the two sign
      combinations, and the axis is open when ``max(−h − o, o − h) ≤ r`` — then, for the
      rectangles still open, the car's two axes. Touching counts as colliding, like shapely's
      ``intersects``.

    |cos θ| or |sin θ| below 1e-100 are taken as 0 (keeps every slab division finite).

    Culling: a rectangle farther than ``max_range`` (plus a margin far above rounding) from the
    body centre cannot change a reading, nor touch the body when farther than the body's
    circumradius, so dropping it changes no bit. :meth:`sense` drops them per car for large
    batches (a padded selection); :meth:`sense_one` uses a grid over ``bounds`` of cells
    ``cell`` m wide whose lists (built lazily, cached) hold the rectangles within that distance
    of any point of the cell, so a step does no culling work at all (at most 1024 cells: larger
    worlds get larger cells). :meth:`sense_one` writes into per-cell scratch buffers: one scene
    must not be used from two threads at once (each env builds its own).
    """

    _MARGIN = 1e-6
    _FLUSH = 1e-100
    _MAX_CELLS = 1024

    def __init__(
        self,
        rects: RectangleArrays,
        beam_angles: NDArray[np.float64],
        half_length: float,
        half_width: float,
        max_range: float,
        bounds: tuple[float, float, float, float] | None = None,
        cell: float | None = None,
    ) -> None:
        k = len(rects)
        self.n_rects = k
        self.n_beams = int(beam_angles.shape[0])
        self.max_range = float(max_range)
        hl, hw = float(half_length), float(half_width)
        self.half_length, self.half_width = hl, hw

        def flush(a: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.where(np.abs(a) < self._FLUSH, 0.0, a)

        ca, sa = flush(rects.axes[0, 0::2]), flush(rects.axes[1, 0::2])
        cp = rects.center_proj.T
        h = rects.half_extents.T
        self.ax = np.ascontiguousarray(np.stack([ca, -sa]))  # o = cx·ax + cy·ay − cp, (2, K)
        self.ay = np.ascontiguousarray(np.stack([sa, ca]))
        self.cp = np.ascontiguousarray(cp)
        self.half = np.ascontiguousarray(h)
        self.w = np.ascontiguousarray(np.stack([cp - h, cp + h]))  # (2, 2, K)
        self.ax2 = np.ascontiguousarray(np.stack([self.ax, self.ax]))
        self.ay2 = np.ascontiguousarray(np.stack([self.ay, self.ay]))
        # hl·C ± hw·S and hl·S ± hw·C as c·reach_c + s·reach_s, with (C, S) = c·(ca, −sa) + s·(sa, ca)
        self.reach_c = np.ascontiguousarray(
            np.stack(
                [[hl * ca - hw * sa, hw * ca - hl * sa], [hl * ca + hw * sa, -hl * sa - hw * ca]]
            )
        )
        self.reach_s = np.ascontiguousarray(
            np.stack(
                [[hl * sa + hw * ca, hl * ca + hw * sa], [hl * sa - hw * ca, hl * ca - hw * sa]]
            )
        )
        cb, sb = np.cos(beam_angles), np.sin(beam_angles)
        cos_rel = flush(ca[:, None] * cb + sa[:, None] * sb)  # cos(φ_b − α_k), (K, B)
        sin_rel = flush(ca[:, None] * sb - sa[:, None] * cb)  # sin(φ_b − α_k)
        self.g_cos = np.ascontiguousarray(np.stack([cos_rel, sin_rel]))  # (2, K, B)
        self.g_sin = np.ascontiguousarray(np.stack([-sin_rel, cos_rel]))
        self.body_radius = math.hypot(hl, hw)
        self._see_range = max(self.max_range, self.body_radius) + self._MARGIN
        self._all = _Tables(self, np.arange(k), k)
        # the grid of cells for sense_one
        self._cells: list[_Tables | None] = []
        self._nx = self._ny = 0
        self._x0 = self._y0 = 0.0
        self._cell = float(cell) if cell is not None else self.max_range / 4.0
        if bounds is not None and k > 0:
            x_min, y_min, x_max, y_max = bounds
            # at most _MAX_CELLS cells (memory of the cached lists on huge worlds)
            area = max(x_max - x_min, 0.0) * max(y_max - y_min, 0.0)
            self._cell = max(self._cell, math.sqrt(area / self._MAX_CELLS))
            self._x0, self._y0 = float(x_min), float(y_min)
            self._nx = max(1, math.ceil((x_max - x_min) / self._cell))
            self._ny = max(1, math.ceil((y_max - y_min) / self._cell))
            self._cells = [None] * (self._nx * self._ny)

    def distances(self, px: float, py: float) -> NDArray[np.float64]:
        """Distance from a point to every rectangle (0 inside), ``(K,)`` m."""
        gap = np.maximum(np.abs(px * self.ax + py * self.ay - self.cp) - self.half, 0.0)
        out: NDArray[np.float64] = np.hypot(gap[0], gap[1])
        return out

    def _tables(self, cx: float, cy: float) -> _Tables:
        """The rectangles that matter for a body centred anywhere in the cell of (cx, cy)."""
        if not (self._nx and math.isfinite(cx) and math.isfinite(cy)):
            return self._all
        i = math.floor((cx - self._x0) / self._cell)
        j = math.floor((cy - self._y0) / self._cell)
        if not (0 <= i < self._nx and 0 <= j < self._ny):
            return self._all
        key = i * self._ny + j
        tables = self._cells[key]
        if tables is None:
            size = self._cell
            dist = self.distances(self._x0 + (i + 0.5) * size, self._y0 + (j + 0.5) * size)
            # the cell's half-diagonal (+ 1 %) bounds how much closer a point of the cell can be
            slack = math.sqrt(0.5) * size * 1.01
            collide = dist <= self.body_radius + self._MARGIN + slack
            see = dist <= self._see_range + slack
            idx = np.concatenate([np.flatnonzero(collide), np.flatnonzero(see & ~collide)])
            tables = self._cells[key] = _Tables(self, idx, int(collide.sum()))
        return tables

    # ------------------------------------------------------------------ one car
    def sense_one(
        self, cx: float, cy: float, c: float, s: float
    ) -> tuple[NDArray[np.float64], bool]:
        """Readings ``(B,)`` and the collision flag of one car (body centre, cos/sin heading)."""
        if -self._FLUSH < c < self._FLUSH:
            c = 0.0
        if -self._FLUSH < s < self._FLUSH:
            s = 0.0
        t = self._tables(cx, cy)
        if t.n_rects == 0:
            return np.full(self.n_beams, self.max_range), False
        a = t.w - cx * t.ax2 - cy * t.ay2
        # d, q, p = c·(g_cos, reach_c, ax) + s·(g_sin, reach_s, ay), in one go
        np.multiply(t.tc, c, out=t.buf)
        np.multiply(t.ts, s, out=t.tmp)
        np.add(t.buf, t.tmp, out=t.buf)
        lidar = _first_hit(a[..., None], t.d, self.max_range)
        m = t.n_collide
        if m == 0:
            return lidar, False
        a = a[:, :, :m]
        cand = self._open_on_rect_axes(a, t.q)
        if not cand.any():
            return lidar, False
        cand &= self._open_on_car_axes(a[1], t.p, t.half)
        return lidar, bool(cand.any())

    # ------------------------------------------------------------------ N cars
    def sense(
        self,
        cx: NDArray[np.float64],
        cy: NDArray[np.float64],
        c: NDArray[np.float64],
        s: NDArray[np.float64],
        *,
        cull: bool | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Readings ``(N, B)`` and collision flags ``(N,)`` of N cars (arrays ``(N,)``).

        ``cull``: test each car's rays only against the rectangles within range (default: when
        N · K ≥ 256); the same numbers either way.
        """
        n, k = cx.shape[0], self.n_rects
        if k == 0:
            return np.full((n, self.n_beams), self.max_range), np.zeros(n, dtype=bool)
        c = np.where(np.abs(c) < self._FLUSH, 0.0, c)[:, None]
        s = np.where(np.abs(s) < self._FLUSH, 0.0, s)[:, None]
        # (…, N, K): the per-car scalars as (N, 1), the tables with an axis for N
        a = (
            self.w[..., None, :]
            - cx[:, None] * self.ax2[..., None, :]
            - cy[:, None] * self.ay2[..., None, :]
        )
        if cull is None:
            cull = n * k >= 256
        if cull:
            near = self._distances_from(a) <= self._see_range  # (N, K)
            k_sel = int(near.sum(axis=1).max())
            if k_sel == 0:
                lidar = np.full((n, self.n_beams), self.max_range)
            else:
                order = np.argsort(~near, axis=1, kind="stable")[:, :k_sel]  # near ones first
                valid = np.take_along_axis(near, order, axis=1)[:, :, None]  # (N, K', 1)
                rows = np.arange(n)[:, None]
                c3, s3 = c[:, :, None], s[:, :, None]
                d = c3 * self.g_cos[:, order] + s3 * self.g_sin[:, order]  # (2, N, K', B)
                lidar = _first_hit(a[:, :, rows, order][..., None], d, self.max_range, valid)
        else:
            d = c[:, :, None] * self.g_cos[:, None] + s[:, :, None] * self.g_sin[:, None]
            lidar = _first_hit(a[..., None], d, self.max_range)
        cand = self._open_on_rect_axes(
            a, c * self.reach_c[..., None, :] + s * self.reach_s[..., None, :]
        )
        cand &= self._open_on_car_axes(
            a[1], c * self.ax[:, None] + s * self.ay[:, None], self.half[:, None]
        )
        return lidar, np.asarray(cand.any(axis=1))

    def _distances_from(self, a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance of the body centre to each rectangle from ``a = (−h − o, h − o)``."""
        gap = np.maximum(np.maximum(a[0], -a[1]), 0.0)  # max(|o| − h, 0)
        out: NDArray[np.float64] = np.hypot(gap[0], gap[1])
        return out

    # ------------------------------------------------------------------ separating axes
    @staticmethod
    def _open_on_rect_axes(a: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Not separated along either axis of the rectangle: ``max(−h − o, o − h) ≤ reach``."""
        aq = np.abs(q)
        m = np.maximum(a[0], -a[1]) <= np.maximum(aq[0], aq[1])
        out: NDArray[np.bool_] = m[0] & m[1]
        return out

    def _open_on_car_axes(
        self, a2: NDArray[np.float64], p: NDArray[np.float64], half: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """Not separated along either axis of the car; ``a2 = h − o``, ``p = (C, S)``."""
        o = half - a2
        ap = np.abs(p)
        along = np.abs(p[0] * o[0] + p[1] * o[1])
        across = np.abs(p[0] * o[1] - p[1] * o[0])
        reach_along = half[0] * ap[0] + half[1] * ap[1]
        reach_across = half[0] * ap[1] + half[1] * ap[0]
        out: NDArray[np.bool_] = (along <= self.half_length + reach_along) & (
            across <= self.half_width + reach_across
        )
        return out


def _first_hit(
    a: NDArray[np.float64],
    d: NDArray[np.float64],
    max_range: float,
    valid: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Slab method: ``a = (−h − o, h − o)`` ``(2, 2, ..., K, 1)``, directions ``d``
    ``(2, ..., K, B)`` in the rectangles' frames; first hit ≥ 0 per ray over K, capped."""
    if np.count_nonzero(d) != d.size:  # a ray exactly parallel to a rectangle's side
        d = np.where(d == 0.0, _TINY, d)
    t = a / d
    lo = np.minimum(t[0], t[1])
    hi = np.maximum(t[0], t[1], out=t[0])
    t_near = np.maximum(lo[0], lo[1])
    t_far = np.minimum(hi[0], hi[1])
    t_near = np.maximum(t_near, 0.0, out=t_near)
    hit = t_far >= t_near
    if valid is not None:
        hit &= valid
    out: NDArray[np.float64] = np.minimum.reduce(t_near, axis=-2, initial=max_range, where=hit)
    return out
