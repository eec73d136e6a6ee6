"""A grid's tables and curves from its run folders alone (no Ray needed).

Each cell's SR / CR / MTSC (TTR where logged, PT for planners) is the mean over its seeds of
each run's final evaluation, with a 95% bootstrap interval over the seeds
(:mod:`safenav_train.bootstrap`), next to the paper's figure; the grid's claims "A ahead of B"
are compared on paired seeds; the curves are the evaluations' SR and CR against env steps, mean
and bootstrap band over the seeds. The same folders give the same bytes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from safenav_core import safe_json

from safenav_train.bootstrap import bootstrap_band, bootstrap_ci, keyed_rng
from safenav_train.grids import HIGHER_IS_BETTER, Cell, Grid, is_planner
from safenav_train.paper import TABLES, paper_row
from safenav_train.report import csv_column, read_csv_log
from safenav_train.runmeta import read_run_config, read_run_meta
from safenav_train.trials import trial_dir, trial_state

METRICS = ("sr", "cr", "mtsc", "ttr", "pt", "cost")
"""The table's metrics: SR, CR (percent), MTSC, TTR (steps), PT (planning time, s), and the
mean episode cost of the final evaluation (all its episodes; compare with the budget d)."""
PAPER_METRICS = ("sr", "cr", "mtsc", "ttr", "pt")
"""The metrics the paper reports (each gets a paper column)."""
HEADS = {"sr": "SR, %", "cr": "CR, %", "mtsc": "MTSC", "ttr": "TTR", "pt": "PT, s", "cost": "cost"}


@dataclass(frozen=True)
class TrialRecord:
    """One finished trial's final figures, read from its run folder."""

    seed: int
    metrics: dict[str, float]
    """The final evaluation's figures by :data:`METRICS` name (NaN: not logged)."""
    budget: int
    """The run's env-step budget (0 for a planner)."""
    wall_s: float
    """Training (or planning) time, s."""
    curve: tuple[tuple[int, float, float], ...] = ()
    """(env steps, SR %, CR %) of every evaluation."""
    cost_limit: float = math.nan
    """The learner's episode-cost budget d (NaN: a learner or planner without one)."""


def read_learner_trial(folder: Path, cell: Cell, seed: int) -> TrialRecord:
    """A learner trial's record; ``ValueError`` if the folder belongs to another cell."""
    where = repr(str(folder))
    meta = read_run_meta(folder)
    _, learner, trainer = read_run_config(folder)
    if (meta.env, meta.algo, trainer.seed) != (cell.env, cell.method, seed):
        raise ValueError(
            f"{where} holds {meta.algo} on {meta.env} seed {trainer.seed}, not the cell "
            f"{cell.cell_id} seed {seed}"
        )
    rows = read_csv_log(folder / "eval.csv")
    if not rows:
        raise ValueError(f"{where}: eval.csv has no evaluation")
    col = {k: csv_column(rows, f"eval/{k}", where) for k in ("success_rate", "collision_rate")}
    steps = csv_column(rows, "global_step", where)
    last = rows[-1:]  # the final evaluation; an empty cell (no success: no MTSC) reads NaN
    final = {
        "sr": 100.0 * col["success_rate"][-1],
        "cr": 100.0 * col["collision_rate"][-1],
        "mtsc": float(csv_column(last, "eval/mtsc", where)[0]),
        "ttr": float(csv_column(last, "eval/ttr", where)[0]),
        "pt": math.nan,
        "cost": float(csv_column(last, "eval/mean_cost", where)[0]),
    }
    progress = read_csv_log(folder / "progress.csv")
    wall = float(csv_column(progress, "time_s", where)[-1]) if progress else math.nan
    curve = zip(steps, col["success_rate"], col["collision_rate"], strict=True)
    return TrialRecord(
        seed,
        final,
        trainer.total_env_steps,
        wall,
        tuple((int(step), 100.0 * sr, 100.0 * cr) for step, sr, cr in curve),
        float(getattr(learner, "cost_limit", math.nan)),
    )


def read_planner_trial(folder: Path, cell: Cell, seed: int) -> TrialRecord:
    """A planner trial's record from its ``results.json`` (as ``apps/plan.py`` writes it)."""
    path = folder / "results.json"
    where = repr(str(path))
    doc = safe_json.obj(safe_json.load(path), where)
    settings = safe_json.obj(safe_json.field(doc, "settings", where), f"{where} field 'settings'")
    planner = safe_json.obj(settings.get("planner"), f"{where} field 'settings.planner'")
    if (settings.get("env"), planner.get("planner"), settings.get("seed")) != (
        cell.env,
        cell.method,
        seed,
    ):
        raise ValueError(f"{where} is not a run of the cell {cell.cell_id} seed {seed}")

    def num(key: str) -> float:
        value = doc.get(key)
        if value is None:
            return math.nan
        return float(safe_json.number(value, f"{where} field {key!r}", lo=-1e12, hi=1e12))

    metrics = {m: num(m) for m in ("sr", "cr", "mtsc", "ttr")} | {"pt": num("pt_median_s")}
    metrics["cost"] = num("mean_cost")
    wall = safe_json.number(
        settings.get("wall_time_s"), f"{where} field 'settings.wall_time_s'", lo=0, hi=1e9
    )
    return TrialRecord(seed, metrics, 0, float(wall))


@dataclass(frozen=True)
class CellRecord:
    cell: Cell
    trials: list[TrialRecord]


def collect(
    root: Path, grid: Grid, partial: bool = False, command: str | None = None
) -> list[CellRecord]:
    """Every cell's finished trials; ``ValueError`` naming each cell and seed whose run is
    missing or unfinished (``partial``: leave those out instead)."""
    cells, missing = [], []
    for cell in grid.cells():
        records = []
        for seed in grid.seeds:
            folder = trial_dir(root, grid, cell, seed)
            state = trial_state(folder, cell, grid.budget)
            if state != "finished":
                missing.append(f"{cell.cell_id} seed {seed} ({state}: {folder})")
                continue
            read = read_planner_trial if cell.is_planner else read_learner_trial
            records.append(read(folder, cell, seed))
        cells.append(CellRecord(cell, records))
    if missing and not partial:
        raise ValueError(
            f"grid {grid.name!r}: {len(missing)} run(s) missing or unfinished under "
            f"{str(root)!r}: {'; '.join(missing[:8])}{' ...' if len(missing) > 8 else ''} "
            f"(run `{command or f'uv run apps/benchmark.py {grid.name}'}` to finish them, or pass "
            "--partial)"
        )
    return cells


def _cost_limit(rec: CellRecord) -> float | None:
    """The cell's budget d (None: none; ``ValueError`` if its seeds ran with different ones)."""
    limits = {t.cost_limit for t in rec.trials if math.isfinite(t.cost_limit)}
    if len(limits) > 1:
        raise ValueError(f"cell {rec.cell.cell_id}: its runs have different budgets d {limits}")
    return limits.pop() if limits else None


def summary(cells: Sequence[CellRecord], seed: int = 0) -> list[dict[str, object]]:
    """One row per cell: estimates per metric, seeds, budget, wall time, paper's figures."""
    rows: list[dict[str, object]] = []
    for rec in cells:
        key = rec.cell.cell_id
        estimates = {
            m: asdict(
                bootstrap_ci([t.metrics[m] for t in rec.trials], keyed_rng(seed, f"{key}/{m}"))
            )
            for m in METRICS
        }
        rows.append(
            {
                "cell": key,
                "env": rec.cell.env,
                "method": rec.cell.method,
                "setting": rec.cell.setting.name,
                "seeds": [t.seed for t in rec.trials],
                "budget": max((t.budget for t in rec.trials), default=0),
                "cost_limit": _cost_limit(rec),
                "wall_s_mean": float(np.mean([t.wall_s for t in rec.trials]))
                if rec.trials
                else math.nan,
                "metrics": estimates,
                "paper": paper_row(rec.cell.env, rec.cell.method),
            }
        )
    return rows


def paired(grid: Grid, cells: Sequence[CellRecord], seed: int = 0) -> list[dict[str, object]]:
    """Every claim of ``grid``, per env and setting: the mean advantage of ``ahead`` over
    ``behind`` (positive: the claim holds; metric units) on the seeds both cells have, with its
    95% bootstrap interval. Verdict: holds (interval above 0), reversed (below) or unresolved."""
    by_key = {(c.cell.env, c.cell.method, c.cell.setting.name): c for c in cells}
    rows: list[dict[str, object]] = []
    for (env, method, setting), rec in by_key.items():
        for claim in (c for c in grid.claims if c.ahead == method):
            if (env, claim.behind, setting) not in by_key:
                continue
            behind = by_key[env, claim.behind, setting].trials
            other = {t.seed: t.metrics[claim.metric] for t in behind}
            sign = 1.0 if HIGHER_IS_BETTER[claim.metric] else -1.0
            diffs = [
                sign * (t.metrics[claim.metric] - other[t.seed])
                for t in rec.trials
                if t.seed in other
            ]
            key = f"{env}/{claim.ahead}>{claim.behind}/{claim.metric}/{setting}"
            est = bootstrap_ci(diffs, keyed_rng(seed, key))
            verdict = "unresolved"
            if est.n and est.low > 0:
                verdict = "holds"
            elif est.n and est.high < 0:
                verdict = "reversed"
            rows.append(
                {
                    "env": env,
                    "setting": setting,
                    "claim": asdict(claim),
                    "advantage": asdict(est),
                    "verdict": verdict,
                }
            )
    return rows


def _paired_markdown(rows: Sequence[dict[str, object]]) -> list[str]:
    if not rows:
        return []
    lines = [
        "",
        "## Paired comparisons",
        "",
        'The paper\'s claims "A ahead of B", on the seeds both ran: the mean advantage of A '
        "(SR: A − B; CR, MTSC, TTR: B − A) [95% bootstrap CI]; *holds* where the whole "
        "interval is above 0.",
        "",
        "| env | claim | metric | seeds | advantage | verdict | source |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        claim: Any = r["claim"]
        est: Any = r["advantage"]
        lines.append(
            f"| {r['env']} | {claim['ahead']} ahead of {claim['behind']} | "
            f"{HEADS[claim['metric']]} | {est['n']} | {_fmt(est, 1)} | {r['verdict']} | "
            f"{claim['source']} |"
        )
    return lines


def _fmt(e: dict[str, float], digits: int) -> str:
    if e["n"] == 0:
        return "–"
    return f"{e['mean']:.{digits}f} [{e['low']:.{digits}f}, {e['high']:.{digits}f}]"


def markdown(
    grid: Grid,
    rows: Sequence[dict[str, object]],
    command: str,
    comparisons: Sequence[dict[str, object]] = (),
) -> str:
    """The tables (one per env) as Markdown, the paper's figure after each of ours."""
    paper = TABLES.get(grid.paper_table or "", "")
    lines = [
        f"# Benchmark grid `{grid.name}`",
        "",
        grid.description,
        "",
        f"Command: `{command}`. Each figure: mean over the seeds of the final evaluation "
        "[95% percentile-bootstrap CI over the seeds]; *paper*: the paper's figure"
        + (f" ({paper})" if paper else "")
        + ". Budget: env steps per run; d: the learner's episode-cost budget, next to the final "
        "evaluation's mean episode cost; wall: mean training time per run, s.",
    ]
    if grid.missing_methods():
        lines += [
            "",
            f"Not registered (or installed) yet, left out: {', '.join(grid.missing_methods())}.",
        ]
    for env in grid.envs:
        env_rows = [r for r in rows if r["env"] == env]
        if not env_rows:
            continue
        used = [
            m
            for m in METRICS
            if any(r["metrics"][m]["n"] for r in env_rows)  # type: ignore[index]
            or any((r["paper"] or {}).get(m) is not None for r in env_rows)  # type: ignore[attr-defined]
        ]
        with_d = any(r.get("cost_limit") is not None for r in env_rows)
        head = ["method", "seeds", "budget", *(["d"] if with_d else [])]
        for m in used:
            head += [HEADS[m], *(["paper"] if m in PAPER_METRICS else [])]
        lines += ["", f"## {env}", "", "| " + " | ".join([*head, "wall, s"]) + " |"]
        lines.append("|" + "---|" * (len(head) + 1))
        for r in env_rows:
            label = str(r["method"]) + ("" if r["setting"] == "default" else f" ({r['setting']})")
            budget = f"{r['budget']:,}" if r["budget"] else "–"
            cells = [label, ",".join(map(str, r["seeds"])) or "–", budget]  # type: ignore[call-overload]
            if with_d:
                cells.append("–" if r.get("cost_limit") is None else f"{r['cost_limit']:g}")
            for m in used:
                p = (r["paper"] or {}).get(m)  # type: ignore[attr-defined]
                digits = 1 if m in ("sr", "cr", "ttr") else 2
                cells.append(_fmt(r["metrics"][m], digits))  # type: ignore[index]
                if m in PAPER_METRICS:
                    cells.append("–" if p is None else f"{p:g}")
            wall = r["wall_s_mean"]
            cells.append("–" if not math.isfinite(wall) else f"{wall:.0f}")  # type: ignore[arg-type]
            lines.append("| " + " | ".join(cells) + " |")
        if not all(is_planner(str(r["method"])) for r in env_rows):  # planners log no curve
            png = f"curves/{env.replace('/', '-')}.png"
            lines += ["", f"Curves: [{png}]({png})"]
    lines += _paired_markdown(comparisons)
    return "\n".join(lines) + "\n"


def _nearest(step: int, every: int) -> int:
    """``step`` filed under the nearest multiple of the evaluation interval (runs evaluate at
    the first vector step past it, which differs by a step or two between seeds)."""
    return step if every <= 0 else round(step / every) * every


Band = tuple[list[int], np.ndarray, np.ndarray, np.ndarray]


def cell_curves(rec: CellRecord, every: int, seed: int = 0) -> dict[str, Band]:
    """``{"sr": band, "cr": band}``, a band being (env steps, mean, low, high) over the cell's
    seeds at the evaluation steps (the nearest multiple of ``every``) every seed reached."""
    by_step = [{_nearest(step, every): (sr, cr) for step, sr, cr in t.curve} for t in rec.trials]
    common = sorted(set.intersection(*(set(b) for b in by_step)))
    bands = {}
    for k, name in enumerate(("sr", "cr")):
        table = np.array([[b[step][k] for step in common] for b in by_step])
        bands[name] = (
            common,
            *bootstrap_band(table, keyed_rng(seed, f"{rec.cell.cell_id}/{name}")),
        )
    return bands


def plot_curves(grid: Grid, cells: Sequence[CellRecord], out: Path, seed: int = 0) -> list[Path]:
    """Per env, SR and CR of the evaluations against env steps: each cell's mean over its
    seeds with a 95% bootstrap band, at the evaluation steps (the nearest multiple of the
    grid's interval) that every seed reached."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out.mkdir(parents=True, exist_ok=True)
    every = grid.budget.eval_interval
    paths = []
    for env in grid.envs:
        learners = [c for c in cells if c.cell.env == env and c.trials and c.trials[0].curve]
        if not learners:
            continue
        fig = Figure(figsize=(9, 3.6), dpi=100)
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, 2)
        for rec in learners:
            curves = cell_curves(rec, every, seed)
            for ax, name in zip(axes, ("sr", "cr"), strict=True):
                steps, mean, low, high = curves[name]
                (line,) = ax.plot(steps, mean, label=rec.cell.cell_id.split("__", 1)[1])
                ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2)
        for ax, head in zip(axes, ("SR, %", "CR, %"), strict=True):
            ax.set_xlabel("env steps")
            ax.set_ylabel(head)
            ax.set_ylim(-2, 102)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"{grid.name}: {env} (mean over seeds, 95% bootstrap band)")
        fig.tight_layout()
        path = out / f"{env.replace('/', '-')}.png"
        fig.savefig(path, metadata={"Software": None})
        paths.append(path)
    return paths


def write_tables(
    root: Path, grid: Grid, out: Path, command: str, seed: int = 0, partial: bool = False
) -> list[Path]:
    """Write ``tables.md``, ``tables.json`` and ``curves/<env>.png`` for ``grid`` into
    ``out``; the same run folders give the same bytes."""
    cells = collect(root, grid, partial, command)
    rows, comparisons = summary(cells, seed), paired(grid, cells, seed)
    out.mkdir(parents=True, exist_ok=True)
    md, js = out / "tables.md", out / "tables.json"
    md.write_text(markdown(grid, rows, command, comparisons))
    doc = {
        "grid": grid.name,
        "command": command,
        "bootstrap_seed": seed,
        "rows": rows,
        "paired": comparisons,
    }
    js.write_text(json.dumps(doc, indent=1, sort_keys=True, allow_nan=True) + "\n")
    return [md, js, *plot_curves(grid, cells, out / "curves", seed)]
