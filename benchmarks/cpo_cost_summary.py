"""Whether CPO held its cost limit: per run folder, the mean training episode cost of each epoch
against the learner's ``cost_limit``, and how often each CPO case was taken.

    uv run python benchmarks/cpo_cost_summary.py runs/cpo/SafeNav-SweepGoal-v0__cpo__seed*/

Reads ``progress.csv`` (``train/epoch_episode_cost``, ``train/cpo_case``) and ``config.json``
(``learner.cost_limit``) of each folder written by ``apps/train.py cpo``; epochs in which no
episode finished have no cost and are left out. Prints one Markdown row per run, with the first
epoch's cost (the initial policy's: above d, CPO starts infeasible) and, per CPO case, the mean
change of the next epoch's cost after an epoch that took it (a recovery step, case 0, should
lower it; whether the steps inside the constraint give it back is what keeps the cost at d or
above); also the mean episode return of the last ten epochs and the policy's mean action std at
the first and the last epoch (``charts/episode_return``, ``train/policy_std``).

    uv run python benchmarks/cpo_cost_summary.py RUN... --plot cost.png

also draws, per run, the episode cost of each epoch against d (recovery epochs marked), the
episode return and the policy's mean action std.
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


def _value(row: dict[str, str], key: str) -> float:
    """``row[key]`` as a float; NaN where the column is missing or empty."""
    value = row.get(key)
    return math.nan if value in (None, "") else float(value)


def _last_mean(rows: list[dict[str, str]], key: str, n: int = 10) -> float:
    """The mean of ``key`` over the last ``n`` rows that have it (NaN: none)."""
    values = [v for v in (_value(r, key) for r in rows) if not math.isnan(v)][-n:]
    return statistics.mean(values) if values else math.nan


def summary(run: Path) -> dict[str, object]:
    """The cost limit, the epochs with a cost, their mean ± SD, the last ten's mean, whether the
    last ten held the limit, and the case counts of one run folder."""
    try:
        limit = float(json.loads((run / "config.json").read_text())["learner"]["cost_limit"])
        with (run / "progress.csv").open() as f:
            rows = list(csv.DictReader(f))
    except (OSError, KeyError, TypeError, ValueError) as err:
        raise SystemExit(f"{run}: not a CPO run folder ({err})") from err
    if not rows or "train/epoch_episode_cost" not in rows[0]:
        raise SystemExit(f"{run}: progress.csv has no train/epoch_episode_cost column")
    costs = []
    for row in rows:
        value = row["train/epoch_episode_cost"]
        if value not in ("", None) and not math.isnan(float(value)):
            costs.append(float(value))
    if not costs:
        raise SystemExit(f"{run}: no epoch finished an episode")
    cases = Counter(
        str(int(float(row["train/cpo_case"]))) for row in rows if row.get("train/cpo_case")
    )
    by_step = [
        (int(float(row["global_step"])), float(row["train/epoch_episode_cost"]), row)
        for row in rows
        if row["train/epoch_episode_cost"] not in ("", None)
        and not math.isnan(float(row["train/epoch_episode_cost"]))
    ]
    changes: dict[str, list[float]] = {}
    for (_, cost, row), (_, after, _) in itertools.pairwise(by_step):
        if row.get("train/cpo_case"):
            changes.setdefault(str(int(float(row["train/cpo_case"]))), []).append(after - cost)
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
        "after": {k: statistics.mean(v) for k, v in sorted(changes.items())},
    }


def plot(runs: list[Path], path: Path) -> Path:
    """Per run (one column): the episode cost of each epoch against d with the recovery epochs
    (case 0) marked, the episode return, and the policy's mean action std, over env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, len(runs), figsize=(4 * len(runs), 7), squeeze=False, sharex="col")
    for col, run in enumerate(runs):
        limit = summary(run)["limit"]
        with (run / "progress.csv").open() as f:
            rows = list(csv.DictReader(f))

        def series(rows: list[dict[str, str]], key: str) -> tuple[list[float], list[float]]:
            pts = [
                (float(r["global_step"]), float(r[key]))
                for r in rows
                if r.get(key) not in ("", None) and not math.isnan(float(r[key]))
            ]
            return [p[0] for p in pts], [p[1] for p in pts]

        ax = axes[0][col]
        x, y = series(rows, "train/epoch_episode_cost")
        ax.plot(x, y, lw=1, label="episode cost")
        rec = [
            (float(r["global_step"]), float(r["train/epoch_episode_cost"]))
            for r in rows
            if r.get("train/cpo_case")
            and int(float(r["train/cpo_case"])) == 0
            and r["train/epoch_episode_cost"] not in ("", None)
        ]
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
            [("charts/episode_return", "episode return"), ("train/policy_std", "policy std")], 1
        ):
            x, y = series(rows, key) if rows and key in rows[0] else ([], [])
            axes[row_i][col].plot(x, y, lw=1)
            axes[row_i][col].set_ylabel(label)
        axes[2][col].set_xlabel("env steps")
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
        "first → last |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in args.runs:
        s = summary(run)
        cases = ", ".join(f"{k}: {v}" for k, v in s["cases"].items())  # type: ignore[attr-defined]
        after = ", ".join(f"{k}: {v:+.1f}" for k, v in s["after"].items())  # type: ignore[attr-defined]
        print(
            f"| {run.name} | {s['limit']:g} | {s['epochs']} | {s['mean']:.1f} ± {s['sd']:.1f} "
            f"| {s['first']:.1f} | {s['last10']:.1f} | {'yes' if s['held'] else 'no'} | {cases} "
            f"| {after} | {s['return10']:.2f} | {s['std'][0]:.2f} → {s['std'][1]:.2f} |"  # type: ignore[index]
        )
    if args.plot is not None:
        print(f"plot: {plot(args.runs, args.plot)}")


if __name__ == "__main__":
    main()
