"""Lyapunov-RRT's tree on the Goal tasks: the hazard checker, RRT* in R² with the paper's
settings, and the same tree for the same seed in a fresh process."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planners.footprint import CircleChecker
from planners.lyapunov.evaluation import LyapunovRRTConfig, tree_config
from planners.planning import PlannerConfig, plan_r2

HALF = 2.0

centres = st.lists(
    st.tuples(st.floats(-HALF, HALF), st.floats(-HALF, HALF)), min_size=0, max_size=8
)
points = st.lists(st.tuples(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5)), min_size=1, max_size=20)


@given(centres=centres, points=points, radius=st.floats(0.0, 0.3))
def test_the_clearance_is_positive_exactly_where_the_disc_is_free(
    centres: list[tuple[float, float]], points: list[tuple[float, float]], radius: float
) -> None:
    checker = CircleChecker(np.array(centres).reshape(-1, 2), 0.2, HALF, radius)
    gap = checker.clearance(points)
    for (x, y), g in zip(points, gap, strict=True):
        if abs(g) > 1e-9:  # away from a touch the two agree
            assert checker.collides(x, y) == (g <= 0)
    # the gap is the distance to the nearest hazard edge or wall, less the radius
    p = np.array(points)
    d = np.linalg.norm(p[:, None] - np.array(centres).reshape(-1, 2)[None], axis=-1)
    nearest = d.min(axis=1) - 0.2 if len(centres) else np.full(len(p), np.inf)
    wall = HALF - np.abs(p).max(axis=1)
    np.testing.assert_allclose(gap, np.minimum(nearest, wall) - radius, atol=1e-12)


def test_bad_checker_input_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="radius"):
        CircleChecker(np.zeros((1, 2)), 0.2, HALF, -0.1)
    with pytest.raises(ValueError, match="half_extent"):
        CircleChecker(np.zeros((1, 2)), 0.2, 0.05, 0.1)
    with pytest.raises(ValueError, match="centres"):
        CircleChecker(np.array([[np.nan, 0.0]]), 0.2, HALF, 0.1)


HAZARDS = np.array([[0.0, 0.0], [0.0, 0.6], [0.0, -0.6]])


def test_the_paper_tree_goes_around_the_hazards_and_spends_its_iterations() -> None:
    config = tree_config(PlannerConfig(), LyapunovRRTConfig(n_max=3000))
    assert config.planner == "rrt-star" and config.max_iterations == 3000
    assert config.planner_range == 5.0 and config.resolution == 0.1
    checker = CircleChecker(HAZARDS, 0.2, HALF, 0.1 + config.inflation)
    result = plan_r2(checker, (-HALF, -HALF, HALF, HALF), (-1.5, 0.0), (1.5, 0.0), config)
    assert result.solved
    assert not any(checker.collides(x, y) for x, y in result.states)
    assert np.allclose(result.states[0], (-1.5, 0.0)) and np.allclose(result.states[-1], (1.5, 0.0))
    assert result.path_length > 3.0  # the straight line is blocked
    assert result.tree_size > 500  # no stop at the first solution: the budget is spent


def test_a_start_inside_a_hazard_is_infeasible() -> None:
    checker = CircleChecker(HAZARDS, 0.2, HALF, 0.1)
    result = plan_r2(checker, (-HALF, -HALF, HALF, HALF), (0.0, 0.05), (1.5, 0.0))
    assert result.status == "infeasible" and "start" in result.message


_CHILD = """
import json, sys
import numpy as np
from planners import seed_process
from planners.footprint import CircleChecker
from planners.lyapunov.evaluation import LyapunovRRTConfig, tree_config
from planners.planning import PlannerConfig, plan_r2
seed_process(int(sys.argv[1]))
hazards = np.array([[0.0, 0.0], [0.0, 0.6], [0.0, -0.6], [0.8, 0.9]])
cfg = tree_config(PlannerConfig(), LyapunovRRTConfig(n_max=2000))
r = plan_r2(CircleChecker(hazards, 0.2, 2.0, 0.25), (-2, -2, 2, 2), (-1.5, 0.3), (1.5, -0.2),
            cfg, keep_tree=True)
print(json.dumps([r.tree_size, r.states.tolist(), r.tree_edges.tolist()]))
"""


def _child(seed: int) -> list[object]:
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(seed)], capture_output=True, text=True, check=True
    )
    result: list[object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def test_the_same_seed_in_a_fresh_process_grows_the_same_tree() -> None:
    a, b, c = _child(5), _child(5), _child(6)
    assert a == b  # tree size, path and every edge
    assert a != c
