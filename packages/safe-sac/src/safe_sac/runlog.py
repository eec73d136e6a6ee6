"""Run-folder logging: CSV files (one row per log event) and TensorBoard scalars.

Resume-safe: a :class:`CsvLog` knows how many rows it has written; a checkpoint stores that count
and the header, and :meth:`CsvLog.resume` cuts the file back to exactly those rows, so rows written
after the checkpoint (or half a row written when the run was killed) disappear and are written
again, once. TensorBoard is reopened with ``purge_step`` for the same reason.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


class CsvLog:
    """An append-only CSV whose header grows when new keys appear (the file is then rewritten)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.fieldnames: list[str] = []
        self.rows = 0

    def write(self, row: Mapping[str, Any]) -> None:
        new = [k for k in row if k not in self.fieldnames]
        if new:
            old_rows = self._read_rows(self.rows) if self.rows else []
            self.fieldnames = [*self.fieldnames, *new]
            self._rewrite(old_rows)
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([_fmt(row.get(k, "")) for k in self.fieldnames])
            f.flush()
            os.fsync(f.fileno())
        self.rows += 1

    def _read_rows(self, n: int) -> list[dict[str, str]]:
        if not self.path.is_file():
            return []
        with self.path.open(newline="") as f:
            reader = csv.DictReader(f)
            out = []
            for i, r in enumerate(reader):
                if i >= n:
                    break
                out.append(r)
        if len(out) < n:
            raise ValueError(
                f"{str(self.path)!r} has {len(out)} complete rows, the checkpoint expects {n}"
            )
        return out

    def _rewrite(self, rows: list[dict[str, str]]) -> None:
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow(self.fieldnames)
        for r in rows:
            writer.writerow([r.get(k, "") or "" for k in self.fieldnames])
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(buf.getvalue())
        os.replace(tmp, self.path)

    def state(self) -> dict[str, Any]:
        return {"fieldnames": list(self.fieldnames), "rows": self.rows}

    def resume(self, state: Mapping[str, Any]) -> None:
        """Cut the file back to the rows and header recorded in a checkpoint."""
        fieldnames = list(state.get("fieldnames", []))
        rows = int(state.get("rows", 0))
        kept = self._read_rows(rows) if rows else []
        self.fieldnames = fieldnames
        self.rows = rows
        if fieldnames:
            self._rewrite(kept)
        elif self.path.exists():
            self.path.unlink()


class RunLogger:
    """CSV (``progress.csv`` for training rows, ``eval.csv`` for evaluation rows) + TensorBoard."""

    def __init__(
        self, run_dir: Path, *, tensorboard: bool = True, purge_step: int | None = None
    ) -> None:
        self.run_dir = Path(run_dir)
        self.progress = CsvLog(self.run_dir / "progress.csv")
        self.eval = CsvLog(self.run_dir / "eval.csv")
        self._tb: Any = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(self.run_dir / "tensorboard"), purge_step=purge_step)

    def log(self, which: str, step: int, row: Mapping[str, Any]) -> None:
        target = self.progress if which == "progress" else self.eval
        target.write({"global_step": step, **row})
        if self._tb is not None:
            for key, value in row.items():
                if isinstance(value, int | float) and not (
                    isinstance(value, float) and math.isnan(value)
                ):
                    self._tb.add_scalar(key, value, step)

    def state(self) -> dict[str, Any]:
        return {"progress": self.progress.state(), "eval": self.eval.state()}

    def resume(self, state: Mapping[str, Any]) -> None:
        self.progress.resume(state["progress"])
        self.eval.resume(state["eval"])

    def flush(self) -> None:
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None
