"""Hypothesis strategies for the POLAMP tests: random rectangle maps, poses and actions."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.maps import PolampMap
from safenav_envs.polamp.simulator import PolampSimulator

WORLD = 40.0

finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def rectangle_rows(draw: st.DrawFn, world: float = WORLD) -> list[float]:
    """One obstacle row (x, y, heading, width, length) that lies inside the world."""
    width = draw(st.floats(0.2, 8.0))
    length = draw(st.floats(0.2, 12.0))
    heading = draw(st.floats(-math.pi, math.pi))
    # keep the whole rectangle inside: its circumradius from each wall
    r = math.hypot(width, length) / 2 + 1e-6
    x = draw(st.floats(r, world - r))
    y = draw(st.floats(r, world - r))
    return [x, y, heading, width, length]


@st.composite
def maps(draw: st.DrawFn, max_obstacles: int = 12) -> PolampMap:
    """A random valid map of 1 … max_obstacles rotated rectangles in a 40 m × 40 m world."""
    rows = draw(st.lists(rectangle_rows(), min_size=1, max_size=max_obstacles))
    return PolampMap(name="random", bounds=(0.0, 0.0, WORLD, WORLD), obstacles=np.array(rows))


def poses(margin: float = 0.0) -> st.SearchStrategy[tuple[float, float, float]]:
    """Rear-axle poses (x, y, θ) with x, y inside the world shrunk by ``margin``."""
    return st.tuples(
        st.floats(margin, WORLD - margin),
        st.floats(margin, WORLD - margin),
        st.floats(-math.pi, math.pi),
    )


@st.composite
def sims_with_poses(
    draw: st.DrawFn, pose: st.SearchStrategy[tuple[float, float, float]], max_poses: int = 6
) -> tuple[PolampSimulator, np.ndarray]:
    """A simulator (default config) on a random map, and 1 … max_poses poses (n, 3) of ``pose``."""
    sim = PolampSimulator(PolampConfig(), draw(maps()))
    return sim, np.array(draw(st.lists(pose, min_size=1, max_size=max_poses)))


SimAndPoses = tuple[PolampSimulator, np.ndarray]
"""What :func:`sims_with_poses` draws."""

actions = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))
"""Actions, including out-of-range ones (clipped by the env)."""
