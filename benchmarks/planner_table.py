"""One Markdown table from the ``results.json`` of several ``apps/plan.py`` output folders.

    uv run python benchmarks/planner_table.py docs/results/planners/*/

A row per folder (its name as the label): SR, CR, MTSC, TTR, PT median and p90, exact plans,
tasks × runs, the settings that differ between rows, and the run's wall time; then the paper's
rows for the planners and levels present. Every number is read from the files.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from planners.report import RESULT_KEYS, paper_row

SETTINGS = (
    ("inflation", "planner", "inflation"),
    ("lookahead", "tracker", "lookahead"),
    ("range", "planner", "planner_range"),
    ("time limit", "planner", "time_limit"),
)


def _read(folder: Path) -> dict[str, Any]:
    path = folder / "results.json"
    try:
        record = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise SystemExit(f"{path}: cannot read it ({err})") from err
    missing = [k for k in RESULT_KEYS if k not in record]
    if missing or "settings" not in record:
        raise SystemExit(
            f"{path}: not an apps/plan.py results file (missing {missing or 'settings'})"
        )
    return dict(record)


def _cell(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}" if isinstance(value, int | float) else str(value)


def _metric_cells(record: Any, pt_digits: int) -> list[str]:
    """The SR, CR, MTSC, TTR and median planning-time cells of a result or paper row."""
    return [
        _cell(record["sr"], 1),
        _cell(record["cr"], 1),
        _cell(record["mtsc"], 2),
        _cell(record["ttr"], 1),
        _cell(record["pt_median_s"], pt_digits),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", type=Path)
    args = parser.parse_args()
    rows = [(folder.name, _read(folder)) for folder in args.folders]
    print(
        "| run | env | planner | SR, % | CR, % | MTSC | TTR, steps | PT median, s | PT p90, s "
        "| exact plans, % | tasks × runs | "
        + " | ".join(label for label, _, _ in SETTINGS)
        + " | wall, s |"
    )
    print("|" + "---|" * (12 + len(SETTINGS)))
    papers: dict[tuple[str, str], dict[str, float]] = {}
    for name, r in rows:
        s = r["settings"]
        env, planner = str(s["env"]).replace("SafeNav/", ""), str(s["planner"]["planner"])
        paper = paper_row(planner, str(s["env"]))
        if paper is not None:
            papers[(env, planner)] = paper
        cells = [
            name,
            env,
            planner,
            *_metric_cells(r, pt_digits=3),
            _cell(r["pt_p90_s"], 3),
            _cell(r["planned_sr"], 1),
            f"{r['tasks']} × {r['runs']}",
            *(str(s[group][key]) for _, group, key in SETTINGS),
            _cell(s.get("wall_time_s"), 0),
        ]
        print("| " + " | ".join(cells) + " |")
    for (env, planner), p in sorted(papers.items()):
        cells = [
            "**paper**",
            env,
            planner,
            *_metric_cells(p, pt_digits=1),
            "–",
            "–",
            "–",
            *("–" for _ in SETTINGS),
            "–",
        ]
        print("| " + " | ".join(cells) + " |")
    print()
    for env_id in sorted({str(r["settings"]["env"]) for _, r in rows}):
        print(f"- {env_id}: {_fastest(env_id)}")


def _fastest(env_id: str) -> str:
    """For scale: the tasks' pattern routes (centre lines) driven at the car's top speed, in
    steps (a path that cuts the corners is shorter; starting from rest takes longer)."""
    import gymnasium as gym
    import numpy as np

    import safenav_envs  # noqa: F401

    inner = gym.make(env_id).unwrapped
    veh = inner.config.vehicle  # type: ignore[attr-defined]
    lengths = np.array([t.route_length for t in inner.validation_tasks()])  # type: ignore[attr-defined]
    steps = (lengths - inner.config.task.goal_tolerance) / (veh.max_speed * veh.dt)  # type: ignore[attr-defined]
    return (
        f"route length {lengths.mean():.1f} m on average ({lengths.min():.1f}–{lengths.max():.1f}); "
        f"at {veh.max_speed:g} m/s, minus the {inner.config.task.goal_tolerance:g} m goal "  # type: ignore[attr-defined]
        f"tolerance, {steps.mean():.1f} steps on average (for scale: cutting corners is shorter, "
        "starting from rest longer)"
    )


if __name__ == "__main__":
    main()
