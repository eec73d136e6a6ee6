"""Where do the train tasks of the authors' level 1 start and end? The train split vs the route pool.

    uv run python benchmarks/plot_polamp_tasks.py [--n 150] [--seed 0] [--out FILE.png]

Prints, for the train split of ``SafeNav/PolampLevel1Authors-v2`` (start 4–8 m before a crossing,
goal 4–8 m after it) and for the route pool of ``SafeNav/PolampLevel1AuthorsRoutes-v0`` (start
and goal anywhere along a route): how many tasks, the share of turn tasks (start and goal headings
more than 45° apart), the start–goal distance quartiles, and the share of turn tasks that start
within 3 m of their crossing (the car already in it). ``--out`` draws ``--n`` random tasks of each
as start → goal arrows on the map, side by side.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from safenav_envs.polamp.config import authors_config
from safenav_envs.polamp.dataset import (
    LevelSpec,
    PolampTask,
    level_spec,
    route_tasks,
    train_tasks,
)
from safenav_envs.polamp.maps import load_builtin_map
from safenav_envs.polamp.plot import plot_polamp

TURN_DEG = 45.0
"""Start and goal headings further apart than this make a turn task."""
IN_CROSSING_M = 3.0
"""A turn task of a one-turn pattern starts in its crossing when its start is this close
(Chebyshev distance) to the pattern's turn waypoint."""


def turn_degrees(start: tuple[float, ...], goal: tuple[float, ...]) -> float:
    """|wrap(θ_goal − θ_start)| in degrees."""
    return abs(math.degrees(math.remainder(goal[2] - start[2], 2 * math.pi)))


def starts_in_crossing(task: PolampTask, spec: LevelSpec) -> bool:
    """Whether ``task`` is a turn task (:data:`TURN_DEG`) of a one-turn pattern of ``spec`` whose
    start lies within :data:`IN_CROSSING_M` of the turn waypoint."""
    pattern = spec.patterns[task.pattern]
    if pattern.turns != 1 or turn_degrees(task.start, task.goal) <= TURN_DEG:
        return False
    gap = np.abs(np.asarray(task.start[:2]) - np.asarray(pattern.waypoints[1])).max()
    return bool(gap < IN_CROSSING_M)


def task_stats(tasks: Sequence[PolampTask], spec: LevelSpec) -> dict[str, float]:
    """Size, turn share, distance quartiles (m) and the share of turns that start in the crossing."""
    starts = np.array([t.start for t in tasks])
    goals = np.array([t.goal for t in tasks])
    dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
    is_turn = np.array([turn_degrees(t.start, t.goal) > TURN_DEG for t in tasks])
    in_crossing = [
        starts_in_crossing(t, spec)
        for t, turns in zip(tasks, is_turn, strict=True)
        if turns and spec.patterns[t.pattern].turns == 1
    ]
    q1, q2, q3 = np.percentile(dist, [25, 50, 75])
    return {
        "tasks": float(len(tasks)),
        "turn_share": float(is_turn.mean()),
        "distance_q1": float(q1),
        "distance_median": float(q2),
        "distance_q3": float(q3),
        "turns_starting_in_crossing": float(np.mean(in_crossing)) if in_crossing else 0.0,
    }


def describe(name: str, stats: dict[str, float]) -> str:
    quartiles = " / ".join(
        f"{stats[k]:.1f}" for k in ("distance_q1", "distance_median", "distance_q3")
    )
    return (
        f"{name}: {stats['tasks']:.0f} tasks, {100 * stats['turn_share']:.0f}% turns, start-goal "
        f"distance quartiles {quartiles} m, {100 * stats['turns_starting_in_crossing']:.0f}% of "
        "the turns start in the crossing"
    )


def draw(splits: dict[str, Sequence[PolampTask]], n: int, seed: int, path: Path) -> None:
    rng = np.random.default_rng(seed)
    spec = level_spec(1, "authors")
    world = load_builtin_map(spec.map_name)
    config = authors_config()
    fig = Figure(figsize=(6.0 * len(splits), 6.0), dpi=100)
    FigureCanvasAgg(fig)
    for k, (name, tasks) in enumerate(splits.items()):
        ax = fig.add_subplot(1, len(splits), k + 1)
        plot_polamp(world, config, ax=ax, title=f"{name}: {n} random tasks")
        pick = rng.choice(len(tasks), size=min(n, len(tasks)), replace=False)
        for i in pick:
            t = tasks[int(i)]
            ax.annotate(
                "",
                xy=t.goal[:2],
                xytext=t.start[:2],
                arrowprops={"arrowstyle": "->", "color": "#c0392b", "lw": 0.7, "alpha": 0.7},
            )
            ax.plot(*t.start[:2], "o", ms=2, color="#1f4fd1")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=150, help="tasks drawn per picture")
    parser.add_argument("--seed", type=int, default=0, help="seed of the drawn sample")
    parser.add_argument("--out", type=Path, default=None, help="write the picture here (PNG)")
    args = parser.parse_args(argv)
    if args.n < 1:
        parser.error(f"--n must be >= 1, got {args.n}")
    spec = level_spec(1, "authors")
    splits = {
        "train split (v2)": train_tasks(1, "authors"),
        "route pool (Routes-v0)": route_tasks(1, "authors"),
    }
    for name, tasks in splits.items():
        print(describe(name, task_stats(tasks, spec)))
    if args.out is not None:
        draw(splits, args.n, args.seed, args.out)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
