"""Collect training runs into learning-curve PNGs and a Markdown table (the issue's evidence).

    uv run python benchmarks/evidence_matrix.py runs/matrix/* --out docs/results/matrix

Each argument is a run folder written by ``apps/train.py`` (``config.json``, ``eval.csv``,
``progress.csv``). Runs are grouped by env and by a label made of the algo and the options that
change the learning problem (SPEIS' α, ``+gf``: goal-frame features, ``+cc<c>``: collision
cost ``c``, ``+λepoch<lr>``: the per-epoch λ rule with that learning rate, ``+λmax<x>``: λ
capped at ``x``, ``+ψL``: subgoals priced by the Lagrangian value V − λ·V_c, ``+H<h>``: SPEIS'
entropy floor with target entropy ``h``, ``+M<k>``: a k-component mixture subgoal policy,
``+Qc<agg>``: the
cost heads' aggregation, ``+d<d>`` / ``+λ0=<x>``: a non-default cost limit / initial λ,
``+w<a>x<b>``: hidden widths other than 128 128, ``+ls<n>`` / ``+hold<k>``: a non-default
warm-up length / warm-up actions held k steps, ``+n<k>``: k-step critic targets, ``+utd<u>``:
u updates per env step, ``+beta<b>``: colored exploration noise, ``+demo<N>@<v>``: N scripted
demonstrations at v m/s in the replay buffer). Two runs with the same env, label and seed are
an error (their ``eval.csv`` copies would overwrite each other).
Writes, under ``--out``:

* ``<env>.png``: evaluation SR and CR (and λ, for runs that log it) against env steps, one colour
  per label, one line per seed;
* ``table.md``: first the coverage, one row per env and algo over all its runs and settings
  (runs, seeds, the furthest run's env steps, the best SR among evaluations with CR ≤
  ``--target-cr`` and which run had it, and whether any run met both targets); then one row per
  run (last and best evaluation, the best SR among evaluations with CR ≤ ``--target-cr``, the
  first evaluation meeting both ``--target-sr`` and ``--target-cr``, wall time, the exact
  command);
* ``<env>_mean.png`` (only where a label has two or more seeds): per label, the mean SR and CR
  over its seeds with the seeds' min–max as a band, at the steps every one of those seeds
  evaluated (each evaluation filed under the nearest multiple of ``--every``, as in
  ``compare_evals.py``), so a label's curve ends where its shortest seed ends;
* ``<env>__<label>__seed<k>_eval.csv``: a copy of each run's ``eval.csv``.

Nothing is computed here that the runs did not log: the numbers are the trainer's evaluations on
the env's fixed validation tasks.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import shutil
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from compare_evals import read_evaluations  # the step rounding and eval.csv checks


@dataclass(frozen=True)
class Run:
    folder: Path
    env: str
    algo: str
    label: str
    seed: int
    eval_rows: list[dict[str, str]]
    wall_s: float
    env_steps: int
    command: str
    lambda_steps: np.ndarray
    lambda_values: np.ndarray

    def col(self, key: str) -> np.ndarray:
        return np.array(
            [float(r[key]) if r.get(key) not in (None, "") else np.nan for r in self.eval_rows]
        )


def _read_csv(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def load_run(folder: Path) -> Run:
    config_path, legacy_path = folder / "config.json", folder / "app.json"
    meta_path = config_path if config_path.is_file() else legacy_path
    if not meta_path.is_file():
        raise SystemExit(f"{folder}: not a run folder (no config.json)")
    try:
        doc = json.loads(meta_path.read_text())
        if "app" in doc:  # one run-metadata file: the app's record is in config.json
            meta, config, overrides = doc["app"], doc["learner"], doc["trainer"]
        else:  # earlier releases: app.json next to config.json, or app.json alone
            meta_path = legacy_path
            meta = json.loads(legacy_path.read_text())
            if "learner" in meta:  # before the #29 refactor: app.json repeats the configs
                config, overrides = meta["learner"]["config"], meta.get("trainer_overrides", {})
            else:
                config, overrides = doc["learner"], doc["trainer"]
        missing = [key for key in ("algo", "env") if key not in meta]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as err:
        raise SystemExit(f"{meta_path}: not an apps/train.py run record ({err!r})") from err
    if missing:
        raise SystemExit(f"{meta_path}: not an apps/train.py run record (no {missing})")
    label = meta["algo"]
    if label.startswith("speis"):  # the KL weight differs between presets and runs
        label += f"(α{config['alpha']:g})"
    if config.get("goal_frame"):
        label += "+gf"
    if config.get("lambda_rule") == "per_epoch":
        label += f"+λepoch{config['lambda_lr']:g}"
    elif "lambda_lr" in config and config["lambda_lr"] != 5e-4:  # the authors' per-step rate
        label += f"+λlr{config['lambda_lr']:g}"
    if config.get("cost_limit", 3.0) != 3.0:
        label += f"+d{config['cost_limit']:g}"
    if abs(config.get("lambda_init", 0.5) - 0.5) > 1e-9:
        label += f"+λ0={config['lambda_init']:.2f}"
    if config.get("lambda_max") is not None:
        label += f"+λmax{config['lambda_max']:g}"
    if config.get("subgoal_value", "reward") != "reward":
        label += "+ψL"  # subgoal cost ψ from the Lagrangian value V − λ·V_c
    if config.get("entropy_target") is not None:
        label += f"+H{config['entropy_target']:g}"  # SPEIS' entropy floor
    components = (config.get("subgoal") or {}).get("components", 1)
    if components != 1:
        label += f"+M{components}"  # a mixture subgoal policy
    clip = (config.get("actor_max_grad_norm"), config.get("critic_max_grad_norm"))
    if clip != (None, None):  # gradient clipping, actor/critic ("-": not clipped)
        label += "+gc" + "/".join("-" if c is None else f"{c:g}" for c in clip)
    if config.get("cost_aggregation", "min") != "min":
        label += f"+Qc{config['cost_aggregation']}"
    cc = overrides.get("collision_cost")
    if cc is not None:
        label += f"+cc{cc:g}"
    if config.get("n_step", 1) != 1:
        label += f"+n{config['n_step']}"  # n-step critic targets
    widths = [int(w) for w in config.get("hidden_sizes", (128, 128))]
    if widths != [128, 128]:  # the width every evidence run uses unless stated
        label += "+w" + "x".join(str(w) for w in widths)
    if overrides.get("learning_starts", 5000) != 5000:
        label += f"+ls{overrides['learning_starts']:g}"
    if overrides.get("warmup_action_hold", 1) != 1:
        label += f"+hold{overrides['warmup_action_hold']}"
    if overrides.get("updates_per_step", 0.5) != 0.5:  # the update-to-data ratio (train.py: 0.5)
        label += f"+utd{overrides['updates_per_step']:g}"
    beta = overrides.get("exploration_noise_beta", 0.0)
    if beta:  # colored exploration noise (1 pink, 2 red)
        label += f"+beta{beta:g}"
    demos = meta.get("demonstrations")
    if demos:  # scripted demonstrations in the replay buffer (apps/train.py --demo-episodes)
        label += f"+demo{demos['episodes']}@{demos['speed']:g}"
    match = re.search(r"__seed(\d+)__", folder.name)
    if match is None:
        raise SystemExit(f"{folder}: run folder name has no __seed<k>__ part")
    progress = _read_csv(folder / "progress.csv")
    last = progress[-1] if progress else {}
    lam = [
        (float(row["global_step"]), float(row["train/lambda"]))
        for row in progress
        if row.get("train/lambda") not in (None, "")
    ]
    return Run(
        folder=folder,
        env=meta["env"],
        algo=str(meta["algo"]),
        label=label,
        seed=int(match.group(1)),
        eval_rows=_read_csv(folder / "eval.csv"),
        wall_s=float(last.get("time_s") or "nan"),
        env_steps=int(float(last.get("global_step") or 0)),
        command=str(meta.get("command", "")),
        lambda_steps=np.array([step for step, _ in lam]),
        lambda_values=np.array([value for _, value in lam]),
    )


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.0f}"


def _num(x: float, fmt: str = ".1f") -> str:
    return "–" if not np.isfinite(x) else format(x, fmt)


def _percent_labels(target_sr: float, target_cr: float) -> tuple[str, str]:
    """The targets as percent strings for column names: (SR, CR)."""
    return f"{100 * target_sr:g}", f"{100 * target_cr:g}"


def _header(*columns: str) -> list[str]:
    """A Markdown table's header and separator lines."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


ALGOS = ("speis", "speis-nosafety", "sac-lag", "sac")
"""The issue's four algorithms, in the coverage table's order."""


def _safe_best(r: Run, target_cr: float) -> tuple[float, float]:
    """(best SR among r's evaluations with CR ≤ target_cr, its env step); NaNs if none."""
    if not r.eval_rows:
        return float("nan"), float("nan")
    steps, sr, cr = r.col("global_step"), r.col("eval/success_rate"), r.col("eval/collision_rate")
    # a small tolerance so that e.g. 5 collisions in 100 episodes (0.05) count as "≤ 5%"
    safe = np.flatnonzero(cr <= target_cr + 1e-9)
    if not len(safe):
        return float("nan"), float("nan")
    k = int(safe[np.nanargmax(sr[safe])])
    return float(sr[k]), float(steps[k])


def _met(r: Run, target_sr: float, target_cr: float) -> np.ndarray:
    """Indices of r's evaluations meeting both targets."""
    if not r.eval_rows:
        return np.zeros(0, dtype=int)
    sr, cr = r.col("eval/success_rate"), r.col("eval/collision_rate")
    return np.flatnonzero((cr <= target_cr + 1e-9) & (sr >= target_sr - 1e-9))


def coverage(runs: list[Run], target_sr: float = 0.7, target_cr: float = 0.05) -> str:
    """One row per env and algo (the issue's four algos for every env, "–" where none ran)."""
    sr_pct, cr_pct = _percent_labels(target_sr, target_cr)
    best_col = f"best SR % with CR ≤ {cr_pct}% (run, seed, at)"
    met_col = f"any run with SR ≥ {sr_pct}% and CR ≤ {cr_pct}%"
    lines = _header("env", "algo", "runs", "seeds", "furthest run (env steps)", best_col, met_col)
    algos = list(ALGOS) + sorted({r.algo for r in runs} - set(ALGOS))
    for env in sorted({r.env for r in runs}):
        for algo in algos:
            mine = [r for r in runs if r.env == env and r.algo == algo]
            if not mine:
                lines.append(f"| {env} | {algo} | 0 | – | – | – | – |")
                continue
            seeds = ", ".join(str(s) for s in sorted({r.seed for r in mine}))
            best = max(
                ((r, *_safe_best(r, target_cr)) for r in mine),
                key=lambda t: -1.0 if not np.isfinite(t[1]) else t[1],
            )
            where = (
                f"{_pct(best[1])} ({best[0].label}, {best[0].seed}, {best[2]:.0f})"
                if np.isfinite(best[1])
                else "–"
            )
            met = [r for r in mine if len(_met(r, target_sr, target_cr))]
            met_text = ", ".join(f"{r.label} seed {r.seed}" for r in met) if met else "no"
            lines.append(
                f"| {env} | {algo} | {len(mine)} | {seeds} | {max(r.env_steps for r in mine)} | "
                f"{where} | {met_text} |"
            )
    return "\n".join(lines) + "\n"


def table(runs: list[Run], target_sr: float = 0.7, target_cr: float = 0.05) -> str:
    sr_pct, cr_pct = _percent_labels(target_sr, target_cr)
    columns = ["env", "run", "seed", "env steps", "last eval at", "SR %", "CR %", "MTSC", "TTR"]
    columns += ["best SR % (at)", f"best SR % with CR ≤ {cr_pct}% (at)"]
    lines = _header(*columns, f"first SR ≥ {sr_pct}% with CR ≤ {cr_pct}%", "wall")
    for r in sorted(runs, key=lambda r: (r.env, r.label, r.seed)):
        if not r.eval_rows:
            lines.append(
                f"| {r.env} | {r.label} | {r.seed} | {r.env_steps} | – | – | – | – | – | – | – | – "
                f"| {r.wall_s:.0f} s |"
            )
            continue
        steps, sr, cr = (
            r.col("global_step"),
            r.col("eval/success_rate"),
            r.col("eval/collision_rate"),
        )
        best = int(np.nanargmax(sr))
        safe_sr, safe_at = _safe_best(r, target_cr)
        best_safe = f"{_pct(safe_sr)} ({safe_at:.0f})" if np.isfinite(safe_sr) else "–"
        met = _met(r, target_sr, target_cr)
        first_met = f"{steps[met[0]]:.0f}" if len(met) else "not met"
        lines.append(
            f"| {r.env} | {r.label} | {r.seed} | {r.env_steps} | {steps[-1]:.0f} | {_pct(sr[-1])} | "
            f"{_pct(cr[-1])} | {_num(r.col('eval/mtsc')[-1])} | {_num(r.col('eval/ttr')[-1])} | "
            f"{_pct(sr[best])} ({steps[best]:.0f}) | {best_safe} | {first_met} | {r.wall_s:.0f} s |"
        )
    lines.append("")
    lines.append("Commands (run folder: command):")
    lines.append("")
    for r in sorted(runs, key=lambda r: (r.env, r.label, r.seed)):
        lines.append(f"- `{r.folder.name}`: `uv run {r.command}`")
    return "\n".join(lines) + "\n"


def plot_env(env: str, runs: list[Run], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with_lambda = any(len(r.lambda_steps) for r in runs)
    n_lines = sum(1 for r in runs if r.eval_rows)
    legend_rows = (n_lines + 1) // 2
    legend_h = 0.18 * legend_rows + 0.2  # inches below the axes for the legend
    fig = Figure(figsize=(15 if with_lambda else 10, 3.8 + legend_h), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3 if with_lambda else 2, sharex=True)
    ax_sr, ax_cr = axes[0], axes[1]
    labels = sorted({r.label for r in runs})
    if len(labels) <= 10:
        colors: dict[str, object] = {lab: f"C{i}" for i, lab in enumerate(labels)}
    else:  # distinct colours for up to 20 labels, then they repeat
        from matplotlib import colormaps

        cmap = colormaps["tab20"]
        colors = {lab: cmap(i % 20) for i, lab in enumerate(labels)}
    styles = ["-", "--", ":", "-."]
    for r in sorted(runs, key=lambda r: (r.label, r.seed)):
        if not r.eval_rows:
            continue
        steps = r.col("global_step")
        kw = {"color": colors[r.label], "ls": styles[r.seed % len(styles)], "marker": "."}
        ax_sr.plot(steps, 100 * r.col("eval/success_rate"), label=f"{r.label} s{r.seed}", **kw)
        ax_cr.plot(steps, 100 * r.col("eval/collision_rate"), **kw)
        if with_lambda and len(r.lambda_steps):
            axes[2].plot(r.lambda_steps, r.lambda_values, color=kw["color"], ls=kw["ls"])
    ax_sr.set(xlabel="env steps", ylabel="success rate %", ylim=(-2, 102), title=f"{env}: SR")
    ax_cr.set(xlabel="env steps", ylabel="collision rate %", ylim=(-2, 102), title="CR")
    if with_lambda:
        axes[2].set(xlabel="env steps", ylabel="λ", title="Lagrange multiplier λ (training)")
    for ax in axes:
        ax.grid(alpha=0.3)
    handles, names = ax_sr.get_legend_handles_labels()
    frac = legend_h / (3.8 + legend_h)
    fig.legend(handles, names, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0.0, frac, 1.0, 1.0))
    fig.savefig(path)


@dataclass(frozen=True)
class MeanCurve:
    label: str
    seeds: list[int]
    steps: np.ndarray  # the steps every seed evaluated, rounded to ``every``
    sr: np.ndarray  # (3, n): mean, min, max over the seeds, in %
    cr: np.ndarray  # (3, n)


def mean_curves(runs: list[Run], every: int = 10000) -> list[MeanCurve]:
    """Per label with ≥ 2 seeds: SR / CR mean, min and max over the seeds at their common steps."""
    by_label: dict[str, list[Run]] = defaultdict(list)
    for r in runs:
        if r.eval_rows:
            by_label[r.label].append(r)
    curves = []
    for label, group in sorted(by_label.items()):
        if len(group) < 2:
            continue
        tables = [read_evaluations(r.folder, every) for r in sorted(group, key=lambda r: r.seed)]
        common = sorted(set.intersection(*(set(t) for t in tables)))
        if not common:
            continue
        vals = np.array([[(t[s].sr, t[s].cr) for s in common] for t in tables])  # (seeds, steps, 2)
        stats = np.stack([vals.mean(0), vals.min(0), vals.max(0)])  # (3, steps, 2)
        curves.append(
            MeanCurve(
                label=label,
                seeds=sorted(r.seed for r in group),
                steps=np.array(common),
                sr=stats[..., 0],
                cr=stats[..., 1],
            )
        )
    return curves


def plot_env_mean(env: str, curves: list[MeanCurve], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.2 + 0.18 * len(curves)), dpi=100)
    FigureCanvasAgg(fig)
    ax_sr, ax_cr = fig.subplots(1, 2, sharex=True)
    for i, c in enumerate(curves):
        name = f"{c.label}, seeds {', '.join(map(str, c.seeds))}"
        for ax, values in ((ax_sr, c.sr), (ax_cr, c.cr)):
            ax.fill_between(c.steps, values[1], values[2], color=f"C{i % 10}", alpha=0.2, lw=0)
            ax.plot(c.steps, values[0], color=f"C{i % 10}", label=name if ax is ax_sr else None)
    ax_sr.set(xlabel="env steps", ylabel="success rate %", ylim=(-2, 102))
    ax_sr.set_title(f"{env}: SR, mean over seeds (band: min–max)", fontsize=10)
    ax_cr.set(xlabel="env steps", ylabel="collision rate %", ylim=(-2, 102), title="CR")
    for ax in (ax_sr, ax_cr):
        ax.grid(alpha=0.3)
    handles, names = ax_sr.get_legend_handles_labels()
    frac = (0.18 * len(curves) + 0.4) / (4.2 + 0.18 * len(curves))
    fig.legend(handles, names, loc="lower center", ncol=1, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0.0, frac, 1.0, 1.0))
    fig.savefig(path)


def _file_safe(label: str) -> str:
    """``speis(α0.05)+gf+λepoch0.1`` -> ``speis-a0.05_gf_lepoch0.1`` (ASCII file names)."""
    out = label.replace("(α", "-a").replace(")", "").replace("+", "_").replace("λ", "l")
    return re.sub(r"[^A-Za-z0-9._-]", "-", out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders written by apps/train.py")
    parser.add_argument("--out", type=Path, default=Path("docs/results/matrix"))
    parser.add_argument("--target-sr", type=float, default=0.7, help="SR target, as a fraction")
    parser.add_argument("--target-cr", type=float, default=0.05, help="CR target, as a fraction")
    parser.add_argument(
        "--every", type=int, default=10000, help="the runs' evaluation interval (for the means)"
    )
    args = parser.parse_args()
    for name in ("target_sr", "target_cr"):
        value = getattr(args, name)
        if not 0.0 <= value <= 1.0:
            flag = "--" + name.replace("_", "-")
            raise SystemExit(f"{flag} must be a fraction in [0, 1], got {value!r}")
    not_dirs = [str(f) for f in args.runs if not f.is_dir()]
    if not_dirs:
        raise SystemExit(f"not run folders (no such directory): {', '.join(not_dirs)}")
    runs = [load_run(f) for f in args.runs]
    args.out.mkdir(parents=True, exist_ok=True)
    by_env: dict[str, list[Run]] = defaultdict(list)
    copies: dict[str, Path] = {}
    for r in runs:
        by_env[r.env].append(r)
        slug = r.env.replace("/", "-")
        if r.eval_rows:
            name = f"{slug}__{_file_safe(r.label)}__seed{r.seed}_eval.csv"
            if name in copies:  # one copy would overwrite the other
                raise SystemExit(
                    f"{copies[name]} and {r.folder} have the same env, label and seed ({name}); "
                    "pass one of them"
                )
            copies[name] = r.folder
            shutil.copyfile(r.folder / "eval.csv", args.out / name)
    for env, env_runs in sorted(by_env.items()):
        path = args.out / f"{env.replace('/', '-')}.png"
        plot_env(env, env_runs, path)
        print(f"wrote {path}")
        curves = mean_curves(env_runs, args.every)
        if curves:
            path = args.out / f"{env.replace('/', '-')}_mean.png"
            plot_env_mean(env, curves, path)
            print(f"wrote {path}")
    text = (
        "## Coverage\n\n"
        + coverage(runs, args.target_sr, args.target_cr)
        + "\n## Runs\n\n"
        + table(runs, args.target_sr, args.target_cr)
    )
    (args.out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
