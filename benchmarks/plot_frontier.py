"""The cost–return frontier (#30): final mean episode cost and SR against the budget d.

    uv run apps/benchmark.py cost-frontier [--only ...]        # train the grid (resumable)
    uv run python benchmarks/plot_frontier.py                   # -> <root>/cost-frontier/tables/
    uv run python benchmarks/plot_frontier.py --partial         # from the runs finished so far

Reads the grid's run folders alone (``safenav_train.tables``: each run's final evaluation, mean
and 95% bootstrap interval over the seeds) and draws, per env, the mean episode cost against d
with the line cost = d (a learner that obeys its budget lies on or under it), and the SR against
d; one line per method and λ rule. Also prints the points as a Markdown table.
"""

from __future__ import annotations

import re
import textwrap
from dataclasses import dataclass
from pathlib import Path

import tyro

from safenav_train.grids import get_grid, narrow
from safenav_train.tables import collect, summary


@dataclass(frozen=True)
class Args:
    root: str = "runs/benchmark"
    """The benchmark app's --root."""
    only: tuple[str, ...] = ()
    """The same --only terms as the grid run (optional)."""
    partial: bool = False
    """Use the finished runs only (cells without one are left out)."""
    out: str | None = None
    """Folder of frontier.png (default <root>/cost-frontier/tables)."""


def _rule(setting: str) -> str:
    return "pid" if setting.endswith("-pid") else "preset rule"


def main(args: Args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = get_grid("cost-frontier")
    if args.only:
        grid = narrow(grid, args.only)
    root = Path(args.root)
    rows = [r for r in summary(collect(root, grid, partial=args.partial)) if r["seeds"]]
    if not rows:
        raise SystemExit(f"no finished cost-frontier runs under {str(root)!r}")
    print("| env | method | λ rule | d | seeds | mean cost [95% CI] | SR, % [95% CI] |")
    print("|---|---|---|---|---|---|---|")
    envs = [e for e in grid.envs if any(r["env"] == e for r in rows)]
    fig, axes = plt.subplots(2, len(envs), figsize=(5.0 * len(envs), 7.5), squeeze=False)
    for col, env in enumerate(envs):
        ax_cost, ax_sr = axes[0][col], axes[1][col]
        env_rows = [r for r in rows if r["env"] == env]
        lines: dict[tuple[str, str], list[dict[str, object]]] = {}
        for r in env_rows:
            lines.setdefault((str(r["method"]), _rule(str(r["setting"]))), []).append(r)
        for (method, rule), points in sorted(lines.items()):
            points.sort(key=lambda r: float(r["cost_limit"]))  # type: ignore[arg-type]
            d = [float(r["cost_limit"]) for r in points]  # type: ignore[arg-type]
            style = "-" if rule == "pid" else "--"
            for ax, metric in ((ax_cost, "cost"), (ax_sr, "sr")):
                est = [r["metrics"][metric] for r in points]  # type: ignore[index]
                mean = [e["mean"] for e in est]
                err = [
                    [e["mean"] - e["low"] for e in est],
                    [e["high"] - e["mean"] for e in est],
                ]
                ax.errorbar(
                    d, mean, yerr=err, fmt="o" + style, capsize=3, label=f"{method}, {rule}"
                )
            for r in points:
                c, s = r["metrics"]["cost"], r["metrics"]["sr"]  # type: ignore[index]
                print(
                    f"| {env} | {method} | {rule} | {float(r['cost_limit']):g} | "  # type: ignore[arg-type]
                    f"{','.join(map(str, r['seeds']))} | "  # type: ignore[call-overload]
                    f"{c['mean']:.2f} [{c['low']:.2f}, {c['high']:.2f}] | "
                    f"{s['mean']:.0f} [{s['low']:.0f}, {s['high']:.0f}] |"
                )
        limits = sorted({float(r["cost_limit"]) for r in env_rows})  # type: ignore[arg-type]
        ax_cost.plot(limits, limits, color="black", lw=1, label="cost = d")
        name = re.sub(r"^SafeNav/|-v0$", "", env)
        ax_cost.set(title=f"{name}: final mean episode cost", xlabel="budget d", ylabel="cost")
        ax_sr.set(title=f"{name}: final success rate", xlabel="budget d", ylabel="SR, %")
        ax_sr.set_ylim(0, 100)
        for ax in (ax_cost, ax_sr):
            ax.set_xscale("log")
            ax.set_xticks(limits, [f"{v:g}" for v in limits])
            ax.grid(alpha=0.3)
        ax_cost.legend(fontsize=8)
    seeds = sorted({s for r in rows for s in r["seeds"]})  # type: ignore[attr-defined]
    budget = max(int(r["budget"]) for r in rows)  # type: ignore[call-overload]
    title = f"cost-frontier: mean and 95% bootstrap CI over seeds {seeds}, {budget:,} env steps"
    title += " (finished runs only)" if args.partial else ""
    fig.suptitle(textwrap.fill(title, width=45 * len(envs)), fontsize=10)
    fig.tight_layout()
    out = Path(args.out) if args.out is not None else root / grid.name / "tables"
    out.mkdir(parents=True, exist_ok=True)
    path = out / "frontier.png"
    fig.savefig(path, dpi=110)
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main(tyro.cli(Args))
