"""SR / CR of training runs at chosen env steps, and two runs compared evaluation by evaluation.

    uv run python benchmarks/compare_evals.py table runs/s15/*/* --steps 50000 100000 200000
    uv run python benchmarks/compare_evals.py matched <run A> <run B> --from 140000 --to 300000
    uv run python benchmarks/compare_evals.py pooled --pair <A seed 0> <B seed 0> \
        --pair <A seed 1> <B seed 1> --from 100000 --to 500000

Each argument is a run folder written by ``apps/train.py`` or an ``eval.csv`` itself (such as the
copies ``evidence_matrix.py`` puts in ``docs/results``). The trainer evaluates a few env steps
after each multiple of its interval (``global_step`` 190002 for the 190k evaluation, with 4
envs), so every evaluation is filed under the nearest multiple of ``--every`` (default 10000);
two evaluations of one run filed under the same step are an error, not a silent pick.

``table`` prints one Markdown row per run: SR / CR in % at each of ``--steps`` ("–" where the run
has no evaluation there), its last evaluation, and how many evaluations met ``--target-sr`` and
``--target-cr`` (with the range of steps they span).

``matched`` takes two runs and, over the steps both evaluated within ``--from`` … ``--to``,
counts where A's SR is higher, equal and lower than B's, and where A's CR is no higher than B's.

``pooled`` does the same for several pairs (one ``--pair A B`` each, typically the same seed of
two algorithms) and prints one Markdown row per pair plus their sum, with the mean SR of A and of
B over the matched steps (the area under the evaluated learning curve, divided by its length).
The pooled counts add up evaluations that are not independent (one run's neighbouring
evaluations are correlated), so read them as a summary, not as a significance test.
Nothing is computed that the runs did not log.
"""

from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Evaluation:
    step: int  # the nearest multiple of ``every`` to the logged global_step
    sr: float  # in %
    cr: float  # in %


def read_evaluations(run: Path, every: int = 10000) -> dict[int, Evaluation]:
    """A run's evaluations keyed by their step rounded to the nearest multiple of ``every``."""
    if every <= 0:
        raise SystemExit(f"--every must be a positive number of env steps, got {every}")
    path = run / "eval.csv" if run.is_dir() else run
    if not path.is_file():
        raise SystemExit(f"{run}: no eval.csv there (expected {path})")
    needed = ("global_step", "eval/success_rate", "eval/collision_rate")
    out: dict[int, Evaluation] = {}
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in needed if c not in (reader.fieldnames or [])]
        if missing:
            raise SystemExit(f"{path}: no column(s) {', '.join(missing)}; not a trainer eval.csv")
        for line, row in enumerate(reader, start=2):
            try:
                raw = int(float(row["global_step"]))
                sr = 100.0 * float(row["eval/success_rate"])
                cr = 100.0 * float(row["eval/collision_rate"])
            except (TypeError, ValueError):
                cells = {c: row.get(c) for c in needed}
                raise SystemExit(f"{path}, line {line}: not a number in {cells}") from None
            for name, rate in (("eval/success_rate", sr), ("eval/collision_rate", cr)):
                if not 0.0 <= rate <= 100.0:  # also false for NaN
                    raise SystemExit(
                        f"{path}, line {line}: {name} {row[name]!r} is not a rate in [0, 1]"
                    )
            step = every * round(raw / every)
            if step in out:
                raise SystemExit(
                    f"{path}, line {line}: global_step {raw} falls on {step} like an earlier "
                    f"evaluation; use a smaller --every"
                )
            out[step] = Evaluation(step, sr, cr)
    return out


def _cell(e: Evaluation | None) -> str:
    return "–" if e is None else f"{e.sr:.0f} / {e.cr:.0f}"


def table_rows(
    runs: list[Path], steps: list[int], every: int, target_sr: float, target_cr: float
) -> list[str]:
    head = "| run | " + " | ".join(f"{s // 1000}k" for s in steps) + " | last | at target |"
    rows = [head, "|" + "---|" * (len(steps) + 3)]
    for run in runs:
        evals = read_evaluations(run, every)
        if not evals:
            rows.append(f"| {run} | " + " | ".join("–" for _ in steps) + " | – | – |")
            continue
        last = evals[max(evals)]
        hits = sorted(s for s, e in evals.items() if e.sr >= target_sr and e.cr <= target_cr)
        at_target = (
            f"{len(hits)} of {len(evals)} ({hits[0] // 1000}k–{hits[-1] // 1000}k)"
            if hits
            else "none"
        )
        cells = " | ".join(_cell(evals.get(s)) for s in steps)
        rows.append(f"| {run} | {cells} | {_cell(last)} at {last.step // 1000}k | {at_target} |")
    return rows


@dataclass(frozen=True)
class Matched:
    steps: list[int]
    sr_higher: int
    sr_equal: int
    sr_lower: int
    cr_not_higher: int


def matched(a: dict[int, Evaluation], b: dict[int, Evaluation], lo: int, hi: int) -> Matched:
    """Compare A against B at every step both evaluated within ``lo`` … ``hi`` (inclusive)."""
    steps = sorted(s for s in a.keys() & b.keys() if lo <= s <= hi)
    return Matched(
        steps=steps,
        sr_higher=sum(a[s].sr > b[s].sr for s in steps),
        sr_equal=sum(a[s].sr == b[s].sr for s in steps),
        sr_lower=sum(a[s].sr < b[s].sr for s in steps),
        cr_not_higher=sum(a[s].cr <= b[s].cr for s in steps),
    )


def pooled_rows(pairs: list[tuple[Path, Path]], every: int, lo: int, hi: int) -> list[str]:
    """One Markdown row per (A, B) pair and a last row summing them, over ``lo`` … ``hi``."""
    head = "| A | B | matched | A's SR higher / equal / lower | A's CR no higher | mean SR A / B |"
    rows = [head, "|---|---|---|---|---|---|"]
    results: list[Matched] = []
    sum_a = sum_b = 0.0
    for pa, pb in pairs:
        a, b = read_evaluations(pa, every), read_evaluations(pb, every)
        r = matched(a, b, lo, hi)
        if not r.steps:
            raise SystemExit(f"--pair {pa} {pb}: no evaluation at a common step in {lo}…{hi}")
        n = len(r.steps)
        ma, mb = sum(a[s].sr for s in r.steps), sum(b[s].sr for s in r.steps)
        rows.append(
            f"| {pa} | {pb} | {n} ({r.steps[0] // 1000}k–{r.steps[-1] // 1000}k) | "
            f"{r.sr_higher} / {r.sr_equal} / {r.sr_lower} | {r.cr_not_higher} of {n} | "
            f"{ma / n:.1f} / {mb / n:.1f} |"
        )
        results.append(r)
        sum_a, sum_b = sum_a + ma, sum_b + mb
    n = sum(len(r.steps) for r in results)
    higher, equal, lower, cr_ok = (
        sum(getattr(r, f) for r in results)
        for f in ("sr_higher", "sr_equal", "sr_lower", "cr_not_higher")
    )
    rows.append(
        f"| all {len(pairs)} pairs | | {n} | {higher} / {equal} / {lower} | "
        f"{cr_ok} of {n} | {sum_a / n:.1f} / {sum_b / n:.1f} |"
    )
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--every", type=int, default=10000, help="the runs' evaluation interval")
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("table", help="SR / CR at chosen steps, one row per run")
    t.add_argument("runs", nargs="+", type=Path)
    t.add_argument("--steps", nargs="+", type=int, required=True)
    t.add_argument("--target-sr", type=float, default=70.0)
    t.add_argument("--target-cr", type=float, default=5.0)
    m = sub.add_parser("matched", help="run A against run B at the steps both evaluated")
    m.add_argument("a", type=Path)
    m.add_argument("b", type=Path)
    m.add_argument("--from", dest="lo", type=int, default=0)
    m.add_argument("--to", dest="hi", type=int, default=10**9)
    q = sub.add_parser("pooled", help="several (A, B) pairs compared like matched, and summed")
    q.add_argument("--pair", nargs=2, type=Path, action="append", required=True, metavar=("A", "B"))
    q.add_argument("--from", dest="lo", type=int, default=0)
    q.add_argument("--to", dest="hi", type=int, default=10**9)
    args = p.parse_args(argv)

    if args.cmd == "table":
        off = [s for s in args.steps if s % args.every]
        if off:
            raise SystemExit(
                f"--steps {off} are not multiples of --every {args.every}: no evaluation is filed there"
            )
        print(
            "\n".join(table_rows(args.runs, args.steps, args.every, args.target_sr, args.target_cr))
        )
        return
    if args.lo > args.hi:
        raise SystemExit(f"--from {args.lo} is after --to {args.hi}")
    if args.cmd == "pooled":
        pairs = [(pa, pb) for pa, pb in args.pair]
        print("\n".join(pooled_rows(pairs, args.every, args.lo, args.hi)))
        return
    a, b = read_evaluations(args.a, args.every), read_evaluations(args.b, args.every)
    r = matched(a, b, args.lo, args.hi)
    if not r.steps:
        raise SystemExit(f"the two runs have no evaluation at a common step in {args.lo}…{args.hi}")
    n = len(r.steps)
    print(f"A: {args.a}\nB: {args.b}")
    print(f"{n} matched evaluations, {r.steps[0] // 1000}k to {r.steps[-1] // 1000}k")
    print(f"A's SR higher at {r.sr_higher}, equal at {r.sr_equal}, lower at {r.sr_lower}")
    print(f"A's CR no higher at {r.cr_not_higher} of {n}")
    best_a = max(a[s].sr for s in r.steps)
    best_b = max(b[s].sr for s in r.steps)
    print(f"best SR in the range: A {best_a:.0f}, B {best_b:.0f}")


if __name__ == "__main__":
    main(sys.argv[1:])
