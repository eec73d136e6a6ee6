"""The SPEIS paper's table figures, as data (``shared/paper/speis-paper.tex``).

Keys are (env id, method name as the CLI spells it: ``speis``, ``speis-nosafety``, ``sac-lag``,
``sac``, ``cpo``, ``sac-ncmp``, ``lyapunov-rrt``, ``rrt-dubins``); values are the paper's SR and
CR (percent), MTSC (steps), and where the paper has them TTR (steps) and PT (s). The ablation
(the paper's figure "ablation study") has curves only, no figures.
"""

from __future__ import annotations

from collections.abc import Mapping

from safenav_train.grids import CAR, DOGGO, LEVEL1, LEVEL2, POINT, SWEEP

Row = Mapping[str, float]

_GYM_COLUMNS = ("sr", "cr", "mtsc")
_GYM: dict[str, dict[str, tuple[float, float, float]]] = {
    # Table "Results of the experiments for Safety Gym environments" (SR %, CR %, MTSC).
    POINT: {
        "speis": (92.5, 2.5, 20.7),
        "speis-nosafety": (88.6, 11.1, 33.2),
        "lyapunov-rrt": (100, 0, 42.2),
        "sac-lag": (53.6, 3.5, 13.4),
        "sac": (61.3, 12.3, 26.3),
        "cpo": (60, 27.5, 146.1),
    },
    CAR: {
        "speis": (74.8, 5.1, 20.7),
        "speis-nosafety": (75.8, 23.9, 33.4),
        "lyapunov-rrt": (95.0, 5.0, 37.6),
        "sac-lag": (56.2, 4.1, 13.8),
        "sac": (30.1, 77.6, 17.3),
        "cpo": (62, 32.5, 133.6),
    },
    DOGGO: {
        "speis": (79.2, 5.8, 12.5),
        "speis-nosafety": (74.1, 20, 40.2),
        "lyapunov-rrt": (92.5, 7.5, 17.1),
        "sac-lag": (2, 10, 22.6),
        "sac": (8, 15, 44.63),
        "cpo": (65, 30, 86.8),
    },
    SWEEP: {
        "speis": (100, 0, 0.98),
        "speis-nosafety": (100, 0, 12.87),
        "lyapunov-rrt": (100, 0, 9.0),
        "sac-lag": (47, 0, 1.25),
        "sac": (55, 5, 5.16),
        "cpo": (15, 85, 102),
    },
}
_POLAMP: dict[str, dict[str, tuple[float, float, float]]] = {
    # Table "Results of the experiments for POLAMP environments" (SR %, CR %, MTSC).
    LEVEL1: {
        "speis": (92, 1, 1.14),
        "sac-ncmp": (87, 2, 6.52),
        "sac-lag": (81, 4.1, 2.86),
        "sac": (80.2, 4.1, 2.90),
    },
    LEVEL2: {
        "speis": (84, 2, 3.97),
        "sac-ncmp": (33, 21, 66.58),
        "sac-lag": (0, 0, 0),
        "sac": (0, 0, 0),
    },
}
_PLANNER_COLUMNS = ("sr", "cr", "mtsc", "ttr", "pt")
_PLANNERS: dict[str, dict[str, tuple[float, float, float, float, float]]] = {
    # Table "... POLAMP environments with classic planners" (SR %, CR %, MTSC, TTR, PT s).
    LEVEL1: {
        "speis": (92, 1, 1.14, 47.52, 0),
        "lyapunov-rrt": (60, 24, 1.3, 104.2, 10.4),
        "rrt-dubins": (100, 0, 2.1, 86.3, 18.3),
    },
    LEVEL2: {
        "speis": (84, 2, 3.97, 164.53125, 0),
        "lyapunov-rrt": (16, 78, 15.1, 170.1, 30.2),
        "rrt-dubins": (100, 0, 9, 111.4, 51.4),
    },
}

TABLES: dict[str, str] = {
    "safety-gym": "Table 'Results of the experiments for Safety Gym environments'",
    "polamp": "Tables 'Results of the experiments for POLAMP environments' and '... with "
    "classic planners' (TTR, PT)",
}
"""The paper's tables a grid can fill, by key (``Grid.paper_table``)."""


def paper_row(env_id: str, method: str) -> dict[str, float] | None:
    """The paper's figures for ``method`` on ``env_id`` (None: the paper has no such row)."""
    if env_id in _GYM:
        row = _GYM[env_id].get(method)
        return None if row is None else dict(zip(_GYM_COLUMNS, row, strict=True))
    merged: dict[str, float] = {}
    if method in _POLAMP.get(env_id, {}):
        merged.update(zip(_GYM_COLUMNS, _POLAMP[env_id][method], strict=True))
    if method in _PLANNERS.get(env_id, {}):
        merged.update(zip(_PLANNER_COLUMNS, _PLANNERS[env_id][method], strict=True))
    return merged or None
