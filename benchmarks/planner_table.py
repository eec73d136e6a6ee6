"""One Markdown table from the ``results.json`` of several ``apps/plan.py`` output folders.

    uv run python benchmarks/planner_table.py docs/results/planners/*/

A row per folder (its name as the label): SR, CR, MTSC, TTR, PT median and p90, exact plans,
tasks × runs, the settings that differ between rows, and the run's wall time; then the paper's
rows for the planners and levels present. Every number is read from the files.

Lyapunov-RRT folders (``--planner lyapunov-rrt``) get a second table: the monitor setting, the
controller's training budget and wall time (``training.json`` next to the controller, written
by ``benchmarks/lyapunov_controller.py``) and the ROA table's build time (its JSON's
``build_seconds``, ``benchmarks/lyapunov_table.py``), each reported apart from the PT.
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
        _cell(record.get("sr"), 1),
        _cell(record.get("cr"), 1),
        _cell(record.get("mtsc"), 2),
        _cell(record.get("ttr"), 1),
        _cell(record.get("pt_median_s"), pt_digits),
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
    lyapunov = [(n, r) for n, r in rows if r["settings"].get("lyapunov")]
    if lyapunov:
        _lyapunov_table(lyapunov)
    for env_id in sorted({str(r["settings"]["env"]) for _, r in rows}):
        if "Polamp" in env_id:
            print(f"- {env_id}: {_fastest(env_id)}")


def _json(path: Path) -> dict[str, Any]:
    try:
        out: dict[str, Any] = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise SystemExit(f"{path}: cannot read it ({err})") from err
    return out


def _lyapunov_table(rows: list[tuple[str, dict[str, Any]]]) -> None:
    """Monitor, controller budget and wall time, table build time, PT: each apart."""
    print()
    print(
        "| run | env | monitor | SR, % | CR, % | PT median, s | controller | env steps | "
        "updates | training wall, s | table build, s | certified levels |"
    )
    print("|" + "---|" * 12)
    for name, r in rows:
        lyap = r["settings"]["lyapunov"]
        stem = Path(str(lyap["controller"]))
        training = _json(stem.parent / "training.json")
        monitor = bool(lyap["monitor"])
        build, certified = "–", "–"
        if monitor:
            table_stem = lyap.get("table") or f"{stem}_roa"
            table = _json(Path(str(table_stem) + ".json"))
            build = _cell(table.get("build_seconds"), 1)
            meta = table.get("meta", {})
            if "certified_levels" in meta:
                certified = f"{meta['certified_levels']} of {len(meta['levels'])}"
        cells = [
            name,
            str(r["settings"]["env"]).replace("SafeNav/", ""),
            ("on" if lyap.get("fallback", "stop") == "stop" else f"on, {lyap['fallback']}")
            if monitor
            else "off",
            _cell(r["sr"], 1),
            _cell(r["cr"], 1),
            _cell(r["pt_median_s"], 3),
            f"{training.get('algo', 'td3')} ({stem.parent.name})",
            str(training["env_steps"]),
            str(training["updates"]),
            _cell(training["wall_time_s"], 0),
            build,
            certified,
        ]
        print("| " + " | ".join(cells) + " |")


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
