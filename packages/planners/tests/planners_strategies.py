"""Shared Hypothesis strategies for the planners tests."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from safenav_envs.polamp.maps import PolampMap

WORLD = 40.0
"""Side of the random worlds, m."""


@st.composite
def maps(draw: st.DrawFn) -> PolampMap:
    """1–8 rotated rectangles inside a 40 m world."""
    rows = []
    for _ in range(draw(st.integers(1, 8))):
        w, length = draw(st.floats(0.3, 8.0)), draw(st.floats(0.3, 10.0))
        r = math.hypot(w, length) / 2 + 1e-6
        rows.append(
            [
                draw(st.floats(r, WORLD - r)),
                draw(st.floats(r, WORLD - r)),
                draw(st.floats(-math.pi, math.pi)),
                w,
                length,
            ]
        )
    return PolampMap(name="random", bounds=(0.0, 0.0, WORLD, WORLD), obstacles=np.array(rows))
