"""The peer's learning curves beside ours: OmniSafe's CPO (its ``progress.csv``, written by
``benchmarks/peer_omnisafe_cpo.py --log-dir DIR``) and a safe-sac CPO run folder
(``apps/train.py cpo``), epoch by epoch over env steps: the mean episode cost against the limit
d and the mean episode return.

    uv run python benchmarks/peer_cpo_curves.py --omnisafe DIR/.../progress.csv \\
        --ours runs/cpo/SafeNav-PointGoal-v0__cpo__seed0__* --out docs/results/cpo-peer

Prints one Markdown row per epoch that both have, and writes ``curves.png`` and ``curves.md``
into ``--out``. The tasks are the nearest equivalents, not the same: OmniSafe runs
Safety-Gymnasium's SafetyPointGoal1-v0 (1000-step episodes, a new goal after each one reached),
safe-sac our PointGoal (600 steps, the episode ends at the goal), so the returns are on different
scales; both count a cost step per step in a hazard against the same d.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import cpo_cost_summary  # benchmarks/: the scripts import each other by name

OURS_RETURN = "charts/episode_return"
PEER_COST, PEER_RETURN, PEER_STEPS = "Metrics/EpCost", "Metrics/EpRet", "TotalEnvSteps"


def _rows(path: Path) -> list[dict[str, str]]:
    try:
        with path.open() as f:
            return list(csv.DictReader(f))
    except OSError as err:
        raise SystemExit(f"{path}: cannot read ({err})") from err


def _number(row: dict[str, str], key: str, path: Path) -> float:
    try:
        return float(row[key])
    except (KeyError, TypeError, ValueError) as err:
        raise SystemExit(f"{path}: column {key!r} missing or not a number ({err})") from err


def peer_curve(progress: Path, epoch_steps: int) -> list[tuple[int, float, float]]:
    """(env steps at the epoch's end, mean episode cost, mean episode return) per OmniSafe
    epoch; the env steps from its ``TotalEnvSteps`` where logged, else epochs × ``epoch_steps``."""
    rows = _rows(progress)
    if not rows:
        raise SystemExit(f"{progress}: no epoch logged")
    out = []
    for i, row in enumerate(rows):
        steps = row.get(PEER_STEPS)
        step = int(float(steps)) if steps not in (None, "") else (i + 1) * epoch_steps
        out.append((step, _number(row, PEER_COST, progress), _number(row, PEER_RETURN, progress)))
    return out


def our_curve(run: Path) -> tuple[list[tuple[int, float, float]], float]:
    """(env steps, the epoch's mean episode cost, the windowed mean return) per epoch of a
    safe-sac CPO run folder, epochs without a finished episode left out; and its cost limit
    (read by ``cpo_cost_summary``, which names a folder it cannot read)."""
    limit, rows = cpo_cost_summary.read_run(run)
    progress = run / "progress.csv"
    curve = [
        (step, cost, _number(row, OURS_RETURN, progress))
        for step, cost, row in cpo_cost_summary.epochs(run, rows)
    ]
    return curve, limit


def table(
    ours: list[tuple[int, float, float]], peer: list[tuple[int, float, float]], limit: float
) -> str:
    """Markdown: per epoch that both runs have (the k-th epoch of each), its env steps and both
    costs and returns."""
    lines = [
        "| epoch | env steps (ours / OmniSafe) | cost, ours | cost, OmniSafe | d | "
        "return, ours (PointGoal) | return, OmniSafe (SafetyPointGoal1) |",
        "|---|---|---|---|---|---|---|",
    ]
    for k, (a, b) in enumerate(zip(ours, peer, strict=False)):
        lines.append(
            f"| {k} | {a[0]} / {b[0]} | {a[1]:.1f} | {b[1]:.1f} | {limit:g} | {a[2]:.2f} "
            f"| {b[2]:.2f} |"
        )
    return "\n".join(lines) + "\n"


def plot(
    ours: list[tuple[int, float, float]],
    peer: list[tuple[int, float, float]],
    limit: float,
    path: Path,
) -> Path:
    """Two panels over env steps, for the epochs both runs have: the episode cost of each epoch
    (both, and d), and the episode return (each on its own axis: the tasks' returns differ in
    scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mine = ours[: len(peer)]  # the epochs both have, as in the table
    fig, (cost, ret) = plt.subplots(1, 2, figsize=(10, 3.6))
    cost.plot([p[0] for p in mine], [p[1] for p in mine], label="safe-sac CPO (PointGoal)")
    cost.plot([p[0] for p in peer], [p[1] for p in peer], label="OmniSafe CPO (SafetyPointGoal1)")
    cost.axhline(limit, color="k", ls="--", lw=1, label=f"d = {limit:g}")
    cost.set_xlabel("env steps")
    cost.set_ylabel("mean episode cost per epoch")
    cost.legend(fontsize=7)
    ret.plot([p[0] for p in mine], [p[2] for p in mine], color="tab:blue")
    ret.set_ylabel("episode return, safe-sac (PointGoal)", color="tab:blue")
    ret.set_xlabel("env steps")
    twin = ret.twinx()
    twin.plot([p[0] for p in peer], [p[2] for p in peer], color="tab:orange")
    twin.set_ylabel("episode return, OmniSafe (SafetyPointGoal1)", color="tab:orange")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--omnisafe", type=Path, required=True, help="OmniSafe's progress.csv")
    parser.add_argument("--ours", type=Path, required=True, help="a safe-sac CPO run folder")
    parser.add_argument("--epoch-steps", type=int, default=20_000, help="OmniSafe's epoch size")
    parser.add_argument("--out", type=Path, default=None, help="write curves.png / curves.md")
    args = parser.parse_args()
    if args.epoch_steps < 1:
        parser.error(f"--epoch-steps must be >= 1, got {args.epoch_steps}")
    peer = peer_curve(args.omnisafe, args.epoch_steps)
    ours, limit = our_curve(args.ours)
    text = table(ours, peer, limit)
    print(text, end="")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "curves.md").write_text(text)
        print(f"plot: {plot(ours, peer, limit, args.out / 'curves.png')}")


if __name__ == "__main__":
    main()
