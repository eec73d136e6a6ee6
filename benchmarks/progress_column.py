"""Min / median / max of one column of training runs' ``progress.csv``, after a given env step.

    uv run python benchmarks/progress_column.py runs/s13/pa1v2_*/* --column train/entropy
    uv run python benchmarks/progress_column.py <run> --column perf/sps --after 25000

Each argument is a run folder written by ``apps/train.py`` (or a ``progress.csv`` itself). Rows
at or before ``--after`` (default 25000: past the POLAMP runs' 20k warm-up) and empty cells
(columns logged only after the warm-up) are left out.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path


def column_values(path: Path, column: str, after: int) -> list[float]:
    """The non-empty values of ``column`` in rows with ``global_step > after``."""
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None or column not in reader.fieldnames:
            names = ", ".join(reader.fieldnames or [])
            raise SystemExit(f"{path}: no column {column!r}; its columns are: {names}")
        values = []
        for line, row in enumerate(reader, start=2):
            try:
                step, cell = int(float(row["global_step"])), row[column]
                if step > after and cell != "":
                    values.append(float(cell))
            except (TypeError, ValueError):
                raise SystemExit(
                    f"{path}, line {line}: not a number (global_step {row.get('global_step')!r}, "
                    f"{column} {row.get(column)!r})"
                ) from None
        return values


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, help="run folders or progress.csv files")
    p.add_argument("--column", required=True, help="a progress.csv column, e.g. train/entropy")
    p.add_argument("--after", type=int, default=25000, help="leave out rows at or before this step")
    args = p.parse_args(argv)
    print(f"| run | rows | min | median | max |  ({args.column}, global_step > {args.after})")
    print("|---|---|---|---|---|")
    for run in args.runs:
        path = run / "progress.csv" if run.is_dir() else run
        if not path.is_file():
            raise SystemExit(f"{run}: no progress.csv there (expected {path})")
        values = column_values(path, args.column, args.after)
        if not values:
            print(f"| {run} | 0 | – | – | – |")
            continue
        print(
            f"| {run} | {len(values)} | {min(values):.2f} | {statistics.median(values):.2f} "
            f"| {max(values):.2f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
