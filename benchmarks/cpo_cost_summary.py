"""Whether CPO held its cost limit: per run folder, the mean training episode cost of each epoch
against the learner's ``cost_limit``, and how often each CPO case was taken.

    uv run python benchmarks/cpo_cost_summary.py runs/cpo/SafeNav-SweepGoal-v0__cpo__seed*/

Reads ``progress.csv`` (``train/epoch_episode_cost``, ``train/cpo_case``) and ``config.json``
(``learner.cost_limit``) of each folder written by ``apps/train.py cpo``; epochs in which no
episode finished have no cost and are left out. Prints one Markdown row per run.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
from collections import Counter
from pathlib import Path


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
    last = costs[-10:]
    return {
        "limit": limit,
        "epochs": len(costs),
        "mean": statistics.mean(costs),
        "sd": statistics.pstdev(costs),
        "last10": statistics.mean(last),
        "held": statistics.mean(last) <= limit,
        "cases": dict(sorted(cases.items())),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="CPO run folders")
    args = parser.parse_args()
    print("| run | d | epochs | episode cost per epoch, mean ± SD | last 10 | held | cases |")
    print("|---|---|---|---|---|---|---|")
    for run in args.runs:
        s = summary(run)
        cases = ", ".join(f"{k}: {v}" for k, v in s["cases"].items())  # type: ignore[attr-defined]
        print(
            f"| {run.name} | {s['limit']:g} | {s['epochs']} | {s['mean']:.1f} ± {s['sd']:.1f} "
            f"| {s['last10']:.1f} | {'yes' if s['held'] else 'no'} | {cases} |"
        )


if __name__ == "__main__":
    main()
