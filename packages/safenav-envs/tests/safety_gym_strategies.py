"""Hypothesis strategies shared by the MuJoCo Goal-task tests."""

from __future__ import annotations

from hypothesis import strategies as st

ROBOTS = ("point", "car", "doggo", "sweep")
IDS = tuple(f"SafeNav/{r.capitalize()}Goal-v0" for r in ROBOTS)

seeds = st.integers(min_value=0, max_value=2**32 - 1)
coords = st.floats(min_value=-2.5, max_value=2.5, allow_nan=False, allow_infinity=False)
headings = st.floats(min_value=-3.2, max_value=3.2, allow_nan=False, allow_infinity=False)
points = st.tuples(coords, coords)
