"""Whether CPO held its cost limit: per run folder, the mean training episode cost of each epoch
against the learner's ``cost_limit``, and how often each CPO case was taken.

    uv run python benchmarks/cpo_cost_summary.py runs/cpo/SafeNav-SweepGoal-v0__cpo__seed*/

Reads ``progress.csv`` (``train/epoch_episode_cost``, ``train/cpo_case``) and ``config.json``
(``learner.cost_limit``) of each folder written by ``apps/train.py cpo``; epochs in which no
episode finished have no cost and are left out. Prints one Markdown row per run, with the first
epoch's cost (the initial policy's: above d, CPO starts infeasible) and, per CPO case, the mean
change of the next epoch's cost after an epoch that took it (a recovery step, case 0, should
lower it; whether the steps inside the constraint give it back is what keeps the cost at d or
above); also the mean episode return of the last ten epochs, the policy's mean action std at
the first and the last epoch, and the training episodes' collision rate at the first epoch and
over the last ten (``charts/episode_return``, ``train/policy_std``, ``charts/collision_rate``:
a collision ends the episode, so fewer crashes mean longer episodes that can cost more).

    uv run python benchmarks/cpo_cost_summary.py RUN... --plot cost.png

also draws, per run, the episode cost of each epoch against d (recovery epochs marked), the
episode return, the policy's mean action std and the collision rate.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import statistics
from collections import Counter
from pathlib import Path

COST, CASE = "train/epoch_episode_cost", "train/cpo_case"
COLLISIONS = "charts/collision_rate"


def _value(row: dict[str, str], key: str, where: Path | None = None) -> float:
    """``row[key]`` as a float; NaN where the column is missing or empty; ``SystemExit``
    naming the file, the column and the value where it is not a number."""
    value = row.get(key)
    if value in (None, ""):
        return math.nan
    try:
        return float(value)
    except ValueError:
        raise SystemExit(f"{where}: column {key!r} holds {value!r}, not a number") from None


def _last_mean(rows: list[dict[str, str]], key: str, n: int = 10) -> float:
    """The mean of ``key`` over the last ``n`` rows that have it (NaN: none)."""
    values = [v for v in (_value(r, key) for r in rows) if not math.isnan(v)][-n:]
    return statistics.mean(values) if values else math.nan


def read_run(run: Path) -> tuple[float, list[dict[str, str]]]:
    """A CPO run folder's cost limit (``config.json``) and ``progress.csv`` rows; ``SystemExit``
    naming the folder when either is missing or malformed."""
    try:
        limit = float(json.loads((run / "config.json").read_text())["learner"]["cost_limit"])
        with (run / "progress.csv").open() as f:
            rows = list(csv.DictReader(f))
    except (OSError, KeyError, TypeError, ValueError) as err:
        raise SystemExit(f"{run}: not a CPO run folder ({err})") from err
    if not rows or COST not in rows[0]:
        raise SystemExit(f"{run}: progress.csv has no {COST} column")
    return limit, rows


def epochs(run: Path, rows: list[dict[str, str]]) -> list[tuple[int, float, dict[str, str]]]:
    """(env steps, the epoch's mean episode cost, the row) of every epoch that finished an
    episode; ``SystemExit`` if none did."""
    where = run / "progress.csv"
    out = [
        (int(_value(row, "global_step", where)), cost, row)
        for row in rows
        if not math.isnan(cost := _value(row, COST, where))
    ]
    if not out:
        raise SystemExit(f"{run}: no epoch finished an episode")
    return out


def _case(row: dict[str, str], where: Path) -> str | None:
    value = _value(row, CASE, where)
    return None if math.isnan(value) else str(int(value))


def summary(run: Path) -> dict[str, object]:
    """The cost limit, the epochs with a cost, their mean ± SD, the last ten's mean, whether the
    last ten held the limit, and the case counts of one run folder."""
    limit, rows = read_run(run)
    by_step = epochs(run, rows)
    where = run / "progress.csv"
    costs = [cost for _, cost, _ in by_step]
    cases = Counter(c for c in (_case(row, where) for row in rows) if c is not None)
    changes: dict[str, list[float]] = {}
    for (_, cost, row), (_, after, _) in itertools.pairwise(by_step):
        if (case := _case(row, where)) is not None:
            changes.setdefault(case, []).append(after - cost)
    last = costs[-10:]
    return {
        "limit": limit,
        "epochs": len(costs),
        "mean": statistics.mean(costs),
        "sd": statistics.pstdev(costs),
        "last10": statistics.mean(last),
        "held": statistics.mean(last) <= limit,
        "cases": dict(sorted(cases.items())),
        "first": costs[0],
        "return10": _last_mean(rows, "charts/episode_return"),
        "std": (_value(rows[0], "train/policy_std"), _value(rows[-1], "train/policy_std")),
        "collisions": (_value(rows[0], COLLISIONS), _last_mean(rows, COLLISIONS)),
        "after": {k: statistics.mean(v) for k, v in sorted(changes.items())},
    }


def _series(rows: list[dict[str, str]], key: str, where: Path) -> tuple[list[float], list[float]]:
    """(env steps, values) of the rows that have a ``key``."""
    pts = [(_value(r, "global_step", where), _value(r, key, where)) for r in rows]
    kept = [p for p in pts if not math.isnan(p[1])]
    return [p[0] for p in kept], [p[1] for p in kept]


def plot(runs: list[Path], path: Path) -> Path:
    """Per run (one column): the episode cost of each epoch against d with the recovery epochs
    (case 0) marked, the episode return, the policy's mean action std and the training
    episodes' collision rate, over env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(4, len(runs), figsize=(4 * len(runs), 9), squeeze=False, sharex="col")
    for col, run in enumerate(runs):
        limit, rows = read_run(run)
        where = run / "progress.csv"
        by_step = epochs(run, rows)

        ax = axes[0][col]
        ax.plot([e[0] for e in by_step], [e[1] for e in by_step], lw=1, label="episode cost")
        rec = [(step, cost) for step, cost, r in by_step if _case(r, where) == "0"]
        ax.scatter(
            [p[0] for p in rec],
            [p[1] for p in rec],
            s=8,
            c="tab:red",
            label="recovery step (case 0)",
            zorder=3,
        )
        ax.axhline(limit, color="k", ls="--", lw=1, label=f"d = {limit:g}")
        ax.set_title(" ".join(run.name.split("__")[:3]), fontsize=8)
        ax.legend(fontsize=7)
        for row_i, (key, label) in enumerate(
            [
                ("charts/episode_return", "episode return"),
                ("train/policy_std", "policy std"),
                (COLLISIONS, "collision rate"),
            ],
            1,
        ):
            x, y = _series(rows, key, where)
            axes[row_i][col].plot(x, y, lw=1)
            axes[row_i][col].set_ylabel(label)
        axes[3][col].set_xlabel("env steps")
    axes[0][0].set_ylabel("episode cost per epoch")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="CPO run folders")
    parser.add_argument("--plot", type=Path, default=None, help="also draw the runs to this PNG")
    args = parser.parse_args()
    print(
        "| run | d | epochs | episode cost per epoch, mean ± SD | first epoch | last 10 | held "
        "| cases | next epoch's cost change after each case | return, last 10 | policy std, "
        "first → last | collision rate, first → last 10 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for run in args.runs:
        s = summary(run)
        cases = ", ".join(f"{k}: {v}" for k, v in s["cases"].items())  # type: ignore[attr-defined]
        after = ", ".join(f"{k}: {v:+.1f}" for k, v in s["after"].items())  # type: ignore[attr-defined]
        print(
            f"| {run.name} | {s['limit']:g} | {s['epochs']} | {s['mean']:.1f} ± {s['sd']:.1f} "
            f"| {s['first']:.1f} | {s['last10']:.1f} | {'yes' if s['held'] else 'no'} | {cases} "
            f"| {after} | {s['return10']:.2f} | {s['std'][0]:.2f} → {s['std'][1]:.2f} "  # type: ignore[index]
            f"| {s['collisions'][0]:.2f} → {s['collisions'][1]:.2f} |"  # type: ignore[index]
        )
    if args.plot is not None:
        print(f"plot: {plot(args.runs, args.plot)}")


if __name__ == "__main__":
    main()
