"""Run-folder logging: CSV files (one row per log event) and TensorBoard scalars.

Resume-safe: a :class:`CsvLog` knows how many rows it has written; a checkpoint stores that count
and the header, and :meth:`CsvLog.resume` cuts the file back to exactly those rows, so rows written
after the checkpoint (or half a row written when the run was killed) disappear and are written
again, once. TensorBoard likewise: on resume the event files are rewritten with exactly the
points up to the checkpoint step, one per tag and step (:func:`compact_tensorboard`), so every
point, the checkpoint step's evaluation included, is in the event stream exactly once.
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
            try:
                for i, r in enumerate(reader):
                    if i >= n:
                        break
                    out.append(r)
            except (csv.Error, UnicodeDecodeError) as err:
                raise ValueError(f"{str(self.path)!r} is not a readable CSV log: {err}") from err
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


def event_files(folder: Path) -> list[Path]:
    """The TensorBoard event files in ``folder``, oldest first."""
    return sorted(folder.glob("events.out.tfevents.*"))


def read_scalars(files: list[Path]) -> list[tuple[str, int, float, float]]:
    """Every scalar (tag, step, value, wall time) of TensorBoard event files, in file order (a
    file cut short by a kill ends where it was cut)."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
    from tensorboard.util import tensor_util

    out: list[tuple[str, int, float, float]] = []
    for path in files:
        events = 0
        try:
            for event in EventFileLoader(str(path)).Load():
                events += 1
                for value in event.summary.value:
                    # the loader turns simple_value into a scalar tensor of the scalars plugin
                    if value.HasField("simple_value"):
                        number = float(value.simple_value)
                    elif value.metadata.plugin_data.plugin_name == "scalars":
                        number = float(tensor_util.make_ndarray(value.tensor).item())
                    else:
                        continue
                    out.append((value.tag, event.step, number, event.wall_time))
        except Exception as err:
            if "DataLoss" not in type(err).__name__:  # not a record cut short by a kill
                raise ValueError(
                    f"{str(path)!r} is not a readable TensorBoard event file: "
                    f"{type(err).__name__}: {err}"
                ) from err
        _check_event_framing(path, events)
    return out


_MAX_RECORD = 1 << 24
"""Largest TFRecord a run's event file holds (one scalar event is about 100 bytes)."""


def _check_event_framing(path: Path, events: int) -> None:
    """The loader stops quietly at any damage; refuse a file it stopped in early. TFRecord
    frames are ``length (8 bytes), crc (4), data, crc (4)``: only the last may be cut short
    (a kill while writing), and every whole frame must have been read as an event."""
    data = path.read_bytes()
    whole = offset = 0
    while offset + 12 <= len(data):
        length = int.from_bytes(data[offset : offset + 8], "little")
        if length > _MAX_RECORD:
            raise ValueError(
                f"{str(path)!r} is not a TensorBoard event file (a record of {length} bytes)"
            )
        if offset + 16 + length > len(data):
            break  # the last record, cut short
        whole += 1
        offset += 16 + length
    if events < whole:
        raise ValueError(
            f"{str(path)!r} is damaged: {whole} records, only the first {events} readable"
        )


def compact_tensorboard(old: list[Path], last_step: int, writer: Any) -> None:
    """Write the points of the event files ``old`` at steps ``<= last_step`` through
    ``writer``, one per (tag, step) (the last written), then remove ``old``."""
    kept: dict[tuple[str, int], tuple[float, float]] = {}
    for tag, step, value, wall in read_scalars(old):
        if step <= last_step:
            kept[(tag, step)] = (value, wall)
    for (tag, step), (value, wall) in sorted(kept.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        writer.add_scalar(tag, value, step, walltime=wall)
    writer.flush()
    for path in old:  # only now: a kill before this leaves duplicates the next resume removes
        path.unlink(missing_ok=True)


class RunLogger:
    """CSV (``progress.csv`` for training rows, ``eval.csv`` for evaluation rows) + TensorBoard.

    ``resume_step``: a resumed run's checkpoint step; the TensorBoard event files are rewritten
    with the points up to it (:func:`compact_tensorboard`)."""

    def __init__(
        self, run_dir: Path, *, tensorboard: bool = True, resume_step: int | None = None
    ) -> None:
        self.run_dir = Path(run_dir)
        self.progress = CsvLog(self.run_dir / "progress.csv")
        self.eval = CsvLog(self.run_dir / "eval.csv")
        self._tb: Any = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            folder = self.run_dir / "tensorboard"
            old = event_files(folder)
            self._tb = SummaryWriter(str(folder))
            if resume_step is not None:
                compact_tensorboard(old, resume_step, self._tb)

    def log(self, which: str, step: int, row: Mapping[str, Any]) -> None:
        target = self.progress if which == "progress" else self.eval
        target.write({"global_step": step, **row})
        if self._tb is not None:
            for key, value in row.items():
                if which != "progress" and key == "updates":
                    continue  # a progress row logs it (twice would be two points at one step)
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
