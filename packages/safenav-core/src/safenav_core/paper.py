"""The SPEIS paper's table figures, as data (``shared/paper/speis-paper.tex``).

The tables below are the paper's, row for row, with the methods spelt as the CLI spells them
(``L-RRT`` is ``lyapunov-rrt``, ``RRT`` is ``rrt-dubins``). :func:`paper_row` answers by
(env id, method): SR and CR (percent), MTSC (steps), and where the paper has them TTR (steps)
and PT (s). The ablation (the paper's figure "ablation study") has curves only, no figures.

The one copy of the paper's figures: ``safenav_train.paper`` (the results document, the
benchmark tables) and ``planners.report`` (the planners' ``results.json``) read them here.
"""

from __future__ import annotations

_ENVS = {
    **{r.lower(): f"SafeNav/{r}Goal-v0" for r in ("Point", "Car", "Doggo")},
    "sweeps": "SafeNav/SweepGoal-v0",
    "1": "SafeNav/PolampLevel1-v0",
    "2": "SafeNav/PolampLevel2-v0",
}

SAFETY_GYM = """
env     method           sr     cr     mtsc
point   speis            92.5   2.5    20.7
point   speis-nosafety   88.6   11.1   33.2
point   lyapunov-rrt     100    0      42.2
point   sac-lag          53.6   3.5    13.4
point   sac              61.3   12.3   26.3
point   cpo              60     27.5   146.1
car     speis            74.8   5.1    20.7
car     speis-nosafety   75.8   23.9   33.4
car     lyapunov-rrt     95.0   5.0    37.6
car     sac-lag          56.2   4.1    13.8
car     sac              30.1   77.6   17.3
car     cpo              62     32.5   133.6
doggo   speis            79.2   5.8    12.5
doggo   speis-nosafety   74.1   20     40.2
doggo   lyapunov-rrt     92.5   7.5    17.1
doggo   sac-lag          2      10     22.6
doggo   sac              8      15     44.63
doggo   cpo              65     30     86.8
sweeps  speis            100    0      0.98
sweeps  speis-nosafety   100    0      12.87
sweeps  lyapunov-rrt     100    0      9.0
sweeps  sac-lag          47     0      1.25
sweeps  sac              55     5      5.16
sweeps  cpo              15     85     102
"""
"""Table "Results of the experiments for Safety Gym environments"."""

POLAMP = """
level   method     sr     cr     mtsc
1       speis      92     1      1.14
1       sac-ncmp   87     2      6.52
1       sac-lag    81     4.1    2.86
1       sac        80.2   4.1    2.90
2       speis      84     2      3.97
2       sac-ncmp   33     21     66.58
2       sac-lag    0      0      0
2       sac        0      0      0
"""
"""Table "Results of the experiments for POLAMP environments"."""

PLANNERS = """
level   method         sr    cr    mtsc   ttr         pt
1       speis          92    1     1.14   47.52       0
1       lyapunov-rrt   60    24    1.3    104.2       10.4
1       rrt-dubins     100   0     2.1    86.3        18.3
2       speis          84    2     3.97   164.53125   0
2       lyapunov-rrt   16    78    15.1   170.1       30.2
2       rrt-dubins     100   0     9      111.4       51.4
"""
"""Table "Results of the experiments for POLAMP environments with classic planners"."""


def _parse(table: str) -> dict[tuple[str, str], dict[str, float]]:
    header, *rows = (line.split() for line in table.strip().splitlines())
    return {
        (_ENVS[row[0]], row[1]): {k: float(v) for k, v in zip(header[2:], row[2:], strict=True)}
        for row in rows
    }


_ROWS = [_parse(SAFETY_GYM), _parse(POLAMP), _parse(PLANNERS)]


def paper_row(env_id: str, method: str) -> dict[str, float] | None:
    """The paper's figures for ``method`` on ``env_id`` (the POLAMP tables merged); None where
    the paper has no such row."""
    merged: dict[str, float] = {}
    for rows in _ROWS:
        merged.update(rows.get((env_id, method), {}))
    return merged or None
