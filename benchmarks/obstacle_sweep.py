"""The obstacle-count sweep (#33, the paper's figure "SPEIS and Lyapunov-RRT with different
numbers of obstacles"): trained policies and Lyapunov-RRT on a Goal task with 2, 4, ..., 10
hazards.

    uv run python benchmarks/obstacle_sweep.py --runs runs/<speis-run> [runs/<sac-lag-run> ...] \\
        --controller docs/results/lyapunov/point/controller --out docs/results/obstacle-sweep

Every policy is trained once, on the env's 8 hazards, and evaluated unchanged (its latest
checkpoint) on the validation tasks of the same env built with ``num_hazards=N``: a
generalization test, as in the paper. The state still lists the 4 nearest hazards; with fewer
than 4 the last slots repeat the farthest (``GoalTaskConfig.num_observed_hazards``).
Lyapunov-RRT plans each task with RRT* and drives it with its controller, with the monitor on
and off (``--lyapunov-settings``). The validation tasks of each N are the env's own list for that
N (drawn from its fixed validation seed), so every method sees the same tasks.

Writes ``sweep.csv`` (one row per method and N), ``sweep.md`` and ``sweep.png`` (SR and CR
against N, one line per method) to ``--out``. ``sweep.csv`` gains each row as soon as it is
measured, so a killed sweep loses one cell at most: run the same command again and the rows
already there (same env, ``--max-tasks`` and ``--seed``) are kept, not measured again. Rows of
other methods in that file stay too, so two commands can fill one sweep (say the controller's
rows while a policy still trains, then ``--runs``); a file of another env, task count or seed is
refused.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import tyro
from tqdm import tqdm

COLUMNS = (
    "env", "max_tasks", "seed", "method", "label", "num_hazards", "tasks", "sr", "cr", "mtsc",
    "mean_cost", "wall_s",
)  # fmt: skip
_NUMBERS = {"seed": int, "num_hazards": int, "tasks": int} | dict.fromkeys(
    ("sr", "cr", "mtsc", "mean_cost", "wall_s"), float
)
"""How the numeric columns read back from ``sweep.csv``."""


@dataclass(frozen=True)
class Args:
    runs: tuple[str, ...] = ()
    """Run folders of trained learners (apps/train.py) on ``--env``; each is evaluated at its
    latest checkpoint."""
    controller: str | None = None
    """Lyapunov-RRT's controller stem (benchmarks/lyapunov_controller.py); None: no
    Lyapunov-RRT rows."""
    env: str = "SafeNav/PointGoal-v0"
    """The Goal env of every method."""
    counts: tuple[int, ...] = (2, 4, 6, 8, 10)
    """The hazard counts N."""
    max_tasks: int | None = None
    """The first N validation tasks of each count (None: all 100)."""
    lyapunov_settings: tuple[Literal["monitor", "no-monitor"], ...] = ("monitor", "no-monitor")
    """Lyapunov-RRT with its monitor on (the method) and off (the POLAMP fork's waypoints)."""
    seed: int = 0
    """OMPL's seed for Lyapunov-RRT (once per process)."""
    out: str = "runs/obstacle-sweep"
    """Folder of sweep.csv, sweep.md and sweep.png."""


def _check(args: Args) -> None:
    if not args.runs and args.controller is None:
        raise SystemExit("error: nothing to evaluate: give --runs and/or --controller")
    from safenav_envs import env_family, registered_ids

    goal_tasks = [i for i in registered_ids() if env_family(i) == "safety-gym"]
    if args.env not in goal_tasks:
        raise SystemExit(f"error: --env: {args.env!r} is not a Goal task (one of {goal_tasks})")
    if not args.counts:
        raise SystemExit("error: --counts names no hazard count")
    for n in args.counts:
        if n < 1:
            raise SystemExit(f"error: --counts: every count must be >= 1, got {n}")
    if args.max_tasks is not None and args.max_tasks < 1:
        raise SystemExit(f"error: --max-tasks must be >= 1, got {args.max_tasks}")
    for run in args.runs:
        if not Path(run).is_dir():
            raise SystemExit(f"error: --runs: {run!r} is not a run folder")
    if args.controller is not None and not Path(f"{args.controller}.safetensors").is_file():
        raise SystemExit(
            f"error: --controller: {args.controller + '.safetensors'!r} does not exist"
        )


class _Rows:
    """The sweep's rows by (label, N): those of ``sweep.csv`` kept from an earlier command, and
    each new one appended to the file as it is measured."""

    def __init__(self, args: Args) -> None:
        self.path = Path(args.out) / "sweep.csv"
        self.ident = {
            "env": args.env,
            "max_tasks": "all" if args.max_tasks is None else str(args.max_tasks),
            "seed": args.seed,
        }
        self.rows: dict[tuple[str, int], dict[str, Any]] = {}
        if self.path.is_file():
            self._read()
        self.kept = len(self.rows)

    def _read(self) -> None:
        with open(self.path, newline="") as f:
            reader = csv.DictReader(f)
            if tuple(reader.fieldnames or ()) != COLUMNS:
                raise SystemExit(
                    f"error: {str(self.path)!r} has columns {reader.fieldnames}, not {COLUMNS}: "
                    "not a sweep of this script; use another --out"
                )
            for i, raw in enumerate(reader, start=2):
                try:
                    row = {k: _NUMBERS[k](v) if k in _NUMBERS else v for k, v in raw.items()}
                except (TypeError, ValueError) as err:
                    raise SystemExit(f"error: {str(self.path)!r} line {i}: {err}") from err
                for key, want in self.ident.items():
                    if row[key] != want:
                        raise SystemExit(
                            f"error: {str(self.path)!r} holds a sweep with {key} {row[key]!r}, "
                            f"this command asks for {want!r}; use another --out"
                        )
                self.rows[(row["label"], row["num_hazards"])] = row

    def has(self, label: str, n: int) -> bool:
        return (label, n) in self.rows

    def add(self, row: dict[str, Any]) -> None:
        row = {**self.ident, **row}
        new = not self.path.is_file()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            if new:
                writer.writeheader()
            writer.writerow(row)
        self.rows[(row["label"], row["num_hazards"])] = row


def _learner_rows(args: Args, bar: tqdm[Any], rows: _Rows) -> None:
    import torch

    from safenav_train import report
    from safenav_train.envs import make_env
    from safenav_train.registry import load_learner
    from safenav_train.runmeta import read_run_meta, resolve_checkpoint

    torch.set_num_threads(1)
    for run in args.runs:
        run_dir, stem = resolve_checkpoint(run)
        learner = load_learner(stem)
        if run_dir is None:
            raise SystemExit(f"error: --runs: {run!r} is a bare checkpoint, not a run folder")
        meta = read_run_meta(run_dir)
        if meta.env != args.env:
            raise SystemExit(f"error: --runs: {run!r} was trained on {meta.env}, not {args.env}")
        label = f"{learner.algo} ({Path(run).name})"
        for n in args.counts:
            if rows.has(label, n):
                bar.update()
                continue
            start = time.perf_counter()
            env = make_env(args.env, meta.variant, meta.reward, num_hazards=n)
            result, _ = report.evaluate_learner(learner, env, max_tasks=args.max_tasks)
            sr, cr = result.percent()
            rows.add(
                {
                    "method": learner.algo,
                    "label": label,
                    "num_hazards": n,
                    "tasks": result.episodes,
                    "sr": sr,
                    "cr": cr,
                    "mtsc": result.mtsc,
                    "mean_cost": result.mean_cost,
                    "wall_s": time.perf_counter() - start,
                }
            )
            bar.update()


def _lyapunov_rows(args: Args, bar: tqdm[Any], rows: _Rows) -> None:
    from planners.evaluation import summarize
    from planners.lyapunov.evaluation import LyapunovRRTConfig, evaluate_run

    assert args.controller is not None
    for setting in args.lyapunov_settings:
        config = LyapunovRRTConfig(controller=args.controller, monitor=setting == "monitor")
        label = f"lyapunov-rrt ({'monitor on' if config.monitor else 'monitor off'})"
        for n in args.counts:
            if rows.has(label, n):
                bar.update()
                continue
            start = time.perf_counter()
            outcomes = evaluate_run(
                args.env,
                config,
                seed=args.seed,
                max_tasks=args.max_tasks,
                env_kwargs={"num_hazards": n},
            )
            s = summarize(outcomes)
            rows.add(
                {
                    "method": "lyapunov-rrt" if config.monitor else "lyapunov-rrt-no-monitor",
                    "label": label,
                    "num_hazards": n,
                    "tasks": s["tasks"],
                    "sr": s["sr"],
                    "cr": s["cr"],
                    "mtsc": s["mtsc"],
                    "mean_cost": sum(o.cost_steps for o in outcomes) / len(outcomes),
                    "wall_s": time.perf_counter() - start,
                }
            )
            bar.update()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "–" if value != value else f"{value:.1f}"
    return str(value)


def write(rows: list[dict[str, Any]], out: Path, command: str, kept: int = 0) -> list[Path]:
    """sweep.csv, sweep.md and sweep.png of ``rows`` in ``out`` (``kept``: how many of them an
    earlier command measured)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    rows = sorted(rows, key=lambda r: (r["label"], r["num_hazards"]))
    with open(out / "sweep.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    earlier = f" ({kept} of the rows kept from an earlier command on this folder)" if kept else ""
    lines = [
        f"`{command}`{earlier}",
        "",
        "| method | hazards | tasks | SR, % | CR, % | MTSC | mean cost | wall, s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['label']} | {r['num_hazards']} | {r['tasks']} | {_fmt(r['sr'])} | {_fmt(r['cr'])} "
        f"| {_fmt(r['mtsc'])} | {r['mean_cost']:.2f} | {r['wall_s']:.0f} |"
        for r in rows
    ]
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    fig, (ax_sr, ax_cr) = plt.subplots(1, 2, figsize=(10, 4))
    for label in dict.fromkeys(r["label"] for r in rows):
        mine = sorted((r for r in rows if r["label"] == label), key=lambda r: r["num_hazards"])
        xs = [r["num_hazards"] for r in mine]
        ax_sr.plot(xs, [r["sr"] for r in mine], marker="o", label=label)
        ax_cr.plot(xs, [r["cr"] for r in mine], marker="o", label=label)
    for ax, name in ((ax_sr, "success rate, %"), (ax_cr, "collision rate, %")):
        ax.set_xlabel("hazards N (policies trained on 8)")
        ax.set_ylabel(name)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    ax_sr.legend(fontsize=8)
    fig.suptitle(f"{rows[0]['tasks']} validation tasks per N")
    fig.tight_layout()
    fig.savefig(out / "sweep.png", dpi=110)
    plt.close(fig)
    return [out / "sweep.csv", out / "sweep.md", out / "sweep.png"]


def main(args: Args, command: str) -> list[dict[str, Any]]:
    """Measure the rows ``args`` asks for that ``--out`` lacks, write the files, and return every
    row of the sweep (sorted by label, then N)."""
    _check(args)
    total = len(args.counts) * (
        len(args.runs) + (len(args.lyapunov_settings) if args.controller else 0)
    )
    rows = _Rows(args)
    with tqdm(total=total, desc="obstacle sweep (method × N)") as bar:
        _learner_rows(args, bar, rows)
        if args.controller is not None:
            _lyapunov_rows(args, bar, rows)
    paths = write(list(rows.rows.values()), Path(args.out), command, rows.kept)
    print((Path(args.out) / "sweep.md").read_text())
    print("wrote:", ", ".join(map(str, paths)))
    return sorted(rows.rows.values(), key=lambda r: (r["label"], r["num_hazards"]))


if __name__ == "__main__":
    import shlex
    import sys

    main(
        tyro.cli(Args, description=__doc__),
        shlex.join(["uv", "run", "python", "benchmarks/obstacle_sweep.py", *sys.argv[1:]]),
    )
