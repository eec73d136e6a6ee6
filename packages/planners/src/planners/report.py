"""The files a planner evaluation leaves: ``results.json``, ``results.md``, ``outcomes.csv``.

``results.json`` holds the summary (:func:`planners.evaluation.summarize`: at least ``sr``,
``cr``, ``mtsc``, ``ttr``, ``pt_median_s``, ``pt_p90_s``, ``planned_sr``, ``tasks``, ``runs``),
the settings that produced it and the paper's row for the same planner and level, when it has
one. ``results.md`` is the same as a Markdown table, ours above the paper's; ``outcomes.csv`` has
one line per (task, run).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import safenav_core.paper

from planners.evaluation import TaskOutcome

__all__ = [
    "RESULT_KEYS",
    "goal_task_env_ids",
    "markdown_table",
    "paper_row",
    "polamp_env_ids",
    "write_report",
]

RESULT_KEYS = ("sr", "cr", "mtsc", "ttr", "pt_median_s", "pt_p90_s", "planned_sr", "tasks", "runs")
"""The keys ``results.json`` always has (beside ``settings`` and ``paper``)."""


def polamp_env_ids() -> list[str]:
    """The registered SafeNav ids of POLAMP envs (the ones the planners drive; the deprecated
    ones too, for one release)."""
    from safenav_envs import deprecated_ids, env_family, registered_ids

    return [i for i in (*registered_ids(), *deprecated_ids()) if env_family(i) == "polamp"]


def paper_row(planner: str, env_id: str) -> dict[str, float] | None:
    """The paper's row for ``planner`` on ``env_id`` (``safenav_core.paper``; None: the paper
    has none), with its PT as ``pt_median_s`` (the key of ``results.json``; the paper's PT is
    one planning time, not said to be a median). RRT* alone has no row in the paper: it is the
    tree inside Lyapunov-RRT."""
    row = safenav_core.paper.paper_row(env_id, planner)
    if row is None:
        return None
    return {("pt_median_s" if k == "pt" else k): v for k, v in row.items()}


def goal_task_env_ids() -> list[str]:
    """The registered SafeNav ids of the Goal tasks (what Lyapunov-RRT drives here)."""
    from safenav_envs import env_family, registered_ids

    return [i for i in registered_ids() if env_family(i) == "safety-gym"]


def _cell(value: Any, digits: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}"


def markdown_table(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """Rows ``(label, summary)`` as the paper's columns: SR, CR, MTSC, TTR, PT (median / p90)."""
    lines = [
        "| | SR, % | CR, % | MTSC | TTR, steps | PT median, s | PT p90, s | exact plans, % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in rows:
        lines.append(
            f"| {label} | {_cell(r.get('sr'), 1)} | {_cell(r.get('cr'), 1)} | "
            f"{_cell(r.get('mtsc'), 2)} | {_cell(r.get('ttr'), 1)} | "
            f"{_cell(r.get('pt_median_s'), 3)} | {_cell(r.get('pt_p90_s'), 3)} | "
            f"{_cell(r.get('planned_sr'), 1)} |"
        )
    return "\n".join(lines) + "\n"


def write_report(
    out: str | os.PathLike[str],
    summary: Mapping[str, Any],
    outcomes: Sequence[TaskOutcome],
    settings: Mapping[str, Any],
) -> dict[str, Path]:
    """Write the three files into ``out`` (which must exist); returns their paths by name."""
    folder = Path(out)
    planner, env_id = str(settings["planner"]["planner"]), str(settings["env"])
    paper = paper_row(planner, env_id)
    record = {**summary, "settings": dict(settings), "paper": paper}
    paths = {
        "results.json": folder / "results.json",
        "results.md": folder / "results.md",
        "outcomes.csv": folder / "outcomes.csv",
    }
    paths["results.json"].write_text(json.dumps(record, indent=2, allow_nan=True) + "\n")
    rows: list[tuple[str, Mapping[str, Any]]] = [
        (f"{planner} (here, {summary['tasks']} tasks × {summary['runs']} runs)", summary)
    ]
    if paper is not None:
        rows.append((f"{planner} (paper)", paper))
    text = f"# {planner} on {env_id}\n\n" + markdown_table(rows)
    paths["results.md"].write_text(text)
    names = [f.name for f in fields(TaskOutcome)]
    with paths["outcomes.csv"].open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=names)
        writer.writeheader()
        for o in outcomes:
            writer.writerow(o.to_dict())
    return paths
