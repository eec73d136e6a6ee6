"""Write ``docs/RESULTS.md`` from checked-in sources only.

The sources (no Ray, no torch, no run folders):

- ``docs/results/where_we_stand.toml``: the opening table, one ``[[row]]`` per target
  (``target``, ``status``, ``evidence``: a Markdown link); short cells only.
- ``safenav_train.paper``: the paper's table figures.
- ``docs/results/paper_rows.toml``: our measured rows next to them, one ``[[row]]`` each
  (table, env, method, seeds, the env step of the figure, extensions, SR / CR / MTSC and for
  planners TTR / PT, the command and the file the figure was copied from).
- ``docs/results/sections/<package>.md``: one short current section per package, in
  :data:`SECTIONS` order.

Usage::

    uv run python benchmarks/results_doc.py            # write docs/RESULTS.md
    uv run python benchmarks/results_doc.py --check    # exit 1 if docs/RESULTS.md is stale
    uv run python benchmarks/results_doc.py --check-journal fca8833
        # every line of docs/RESULTS.md at that commit is in docs/journal/, unchanged

Every error names the file, the row and the field.
"""

from __future__ import annotations

import argparse
import difflib
import re
import subprocess
import sys
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from safenav_train import paper

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
OUTPUT = DOCS / "RESULTS.md"
WHERE_WE_STAND = DOCS / "results" / "where_we_stand.toml"
PAPER_ROWS = DOCS / "results" / "paper_rows.toml"
SECTIONS_DIR = DOCS / "results" / "sections"
JOURNAL = DOCS / "journal"

SECTIONS = (
    "safe-sac",
    "safenav-envs",
    "goal-her",
    "planners",
    "speis",
    "sac-ncmp",
    "cpo",
    "benchmark",
)
"""The package sections, in the order they appear; each is ``sections/<name>.md``."""

STATUSES = ("met", "partly met", "not met", "in progress", "not run")
MAX_CELL = 180
"""A cell longer than this is a paragraph: it belongs in a section or the journal."""

_ENV_IDS = {
    "point": "SafeNav/PointGoal-v0",
    "car": "SafeNav/CarGoal-v0",
    "doggo": "SafeNav/DoggoGoal-v0",
    "sweeps": "SafeNav/SweepGoal-v0",
    "1": "SafeNav/PolampLevel1-v0",
    "2": "SafeNav/PolampLevel2-v0",
}


@dataclass(frozen=True)
class PaperTable:
    """One table of the paper: its figures by (env id, method), in the paper's row order."""

    key: str
    title: str
    metrics: tuple[str, ...]
    rows: tuple[tuple[str, str, Mapping[str, float]], ...]

    @property
    def envs(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(env for env, _, _ in self.rows))


def parse_paper_table(key: str, title: str, text: str) -> PaperTable:
    """A whitespace table of ``safenav_train.paper`` (header ``env method metric...``)."""
    header, *lines = (line.split() for line in text.strip().splitlines())
    metrics = tuple(header[2:])
    rows = []
    for cells in lines:
        if len(cells) != len(header):
            raise ValueError(
                f"paper table {key!r}: row {cells} has {len(cells)} cells, not {len(header)}"
            )
        values = {m: float(v) for m, v in zip(metrics, cells[2:], strict=True)}
        rows.append((_ENV_IDS[cells[0]], cells[1], values))
    return PaperTable(key, title, metrics, tuple(rows))


PAPER_TABLES = (
    parse_paper_table(
        "safety-gym", "Results of the experiments for Safety Gym environments", paper.SAFETY_GYM
    ),
    parse_paper_table("polamp", "Results of the experiments for POLAMP environments", paper.POLAMP),
    parse_paper_table(
        "planners",
        "Results of the experiments for POLAMP environments with classic planners",
        paper.PLANNERS,
    ),
)
ABLATION_METHODS = ("sac", "sac-lag", "speis-nosafety", "speis")
"""The paper's ablation (a figure of curves on point, no figures): these four on PointGoal."""
TABLE_KEYS = (*(t.key for t in PAPER_TABLES), "ablation")


@dataclass(frozen=True)
class StandRow:
    """One row of "where we stand"."""

    target: str
    status: str
    evidence: str


@dataclass(frozen=True)
class OurRow:
    """One measured row next to a paper table; every figure is copied from ``source``."""

    table: str
    env: str
    method: str
    seeds: tuple[int, ...]
    at: str
    """The env step (planners: tasks × runs) the figures are from."""
    budget: str
    """The run's budget (env steps; planners: the time per plan)."""
    extensions: str
    """What differs from the paper's setting ("none" where nothing does)."""
    sr: float
    cr: float
    mtsc: float | None
    ttr: float | None
    pt: float | None
    command: str
    source: str


@dataclass(frozen=True)
class Curves:
    """Learning curves (PNG) for one env of one table."""

    table: str
    env: str
    label: str
    link: str


# --- reading the sources ------------------------------------------------------------------


def _load_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"{path}: missing") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML: {err}") from None


def _rows(path: Path, data: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    rows = data.get("row")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f"{path}: needs one or more [[row]] tables, got {rows!r}")
    return rows


def check_cell(value: str, where: str) -> str:
    """``value`` as a table cell: one line, no ``|``, at most :data:`MAX_CELL` characters."""
    if "|" in value or value.splitlines() != [value]:
        raise ValueError(f"{where}: a table cell has no line breaks and no '|': {value!r}")
    if len(value) > MAX_CELL:
        raise ValueError(
            f"{where}: {len(value)} characters is a paragraph, not a cell (at most {MAX_CELL}): "
            f"{value!r}"
        )
    if not value.strip():
        raise ValueError(f"{where}: empty")
    return value


def _text(row: Mapping[str, Any], field: str, where: str, *, cell: bool = True) -> str:
    value = row.get(field)
    if not isinstance(value, str):
        raise ValueError(f"{where}: field {field!r} must be a string, got {value!r}")
    return check_cell(value, f"{where}: field {field!r}") if cell else value


def _number(row: Mapping[str, Any], field: str, where: str, *, optional: bool) -> float | None:
    value = row.get(field)
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
        raise ValueError(f"{where}: field {field!r} must be a number ≥ 0, got {value!r}")
    return float(value)


_LINK = re.compile(r"\]\(([^)\s]+)\)")


def check_links(text: str, where: str, base: Path = DOCS) -> None:
    """Every relative Markdown link in ``text`` names a file that exists (relative to ``base``,
    the folder of RESULTS.md); anchors within the document are not checked."""
    for target in _LINK.findall(text):
        if target.startswith(("#", "http://", "https://")):
            continue
        path = target.split("#", 1)[0]
        if not (base / path).exists():
            raise ValueError(f"{where}: the link target {target!r} does not exist under {base}")


def read_where_we_stand(path: Path = WHERE_WE_STAND) -> list[StandRow]:
    rows = []
    for i, row in enumerate(_rows(path, _load_toml(path))):
        where = f"{path.name}: row {i + 1}"
        unknown = set(row) - {"target", "status", "evidence"}
        if unknown:
            raise ValueError(f"{where}: unknown fields {sorted(unknown)}")
        status = _text(row, "status", where)
        if status not in STATUSES:
            raise ValueError(f"{where}: field 'status' is {status!r}, not one of {STATUSES}")
        evidence = _text(row, "evidence", where)
        if not _LINK.search(evidence):
            raise ValueError(f"{where}: field 'evidence' needs a Markdown link: {evidence!r}")
        check_links(evidence, f"{where}: field 'evidence'")
        rows.append(StandRow(_text(row, "target", where), status, evidence))
    return rows


_OUR_FIELDS = set(OurRow.__dataclass_fields__)


def read_paper_rows(path: Path = PAPER_ROWS) -> list[OurRow]:
    rows = []
    for i, row in enumerate(_rows(path, _load_toml(path))):
        where = f"{path.name}: row {i + 1}"
        unknown = set(row) - _OUR_FIELDS
        if unknown:
            raise ValueError(f"{where}: unknown fields {sorted(unknown)}")
        table = _text(row, "table", where)
        if table not in TABLE_KEYS:
            raise ValueError(f"{where}: field 'table' is {table!r}, not one of {TABLE_KEYS}")
        env, method = _text(row, "env", where), _text(row, "method", where)
        envs = (
            ("SafeNav/PointGoal-v0",)
            if table == "ablation"
            else next(t for t in PAPER_TABLES if t.key == table).envs
        )
        if env not in envs:
            raise ValueError(
                f"{where}: field 'env' is {env!r}, not an env of table {table!r}: {envs}"
            )
        seeds = row.get("seeds")
        if (
            not isinstance(seeds, list)
            or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
        ):
            raise ValueError(f"{where}: field 'seeds' must be a list of seeds ≥ 0, got {seeds!r}")
        source = _text(row, "source", where)
        check_links(f"]({source})", f"{where}: field 'source'")
        rows.append(
            OurRow(
                table=table,
                env=env,
                method=method,
                seeds=tuple(seeds),
                at=_text(row, "at", where),
                budget=_text(row, "budget", where),
                extensions=_text(row, "extensions", where),
                sr=_required(_number(row, "sr", where, optional=False)),
                cr=_required(_number(row, "cr", where, optional=False)),
                mtsc=_number(row, "mtsc", where, optional=True),
                ttr=_number(row, "ttr", where, optional=True),
                pt=_number(row, "pt", where, optional=True),
                command=_text(row, "command", where, cell=False).strip(),
                source=source,
            )
        )
        if "\n" in rows[-1].command or "`" in rows[-1].command:
            raise ValueError(f"{where}: field 'command' is one line without backticks")
    return rows


def read_curves(path: Path = PAPER_ROWS) -> list[Curves]:
    """The ``[[curves]]`` tables of ``path`` (optional): table, env, label, link."""
    out = []
    for i, row in enumerate(_load_toml(path).get("curves", [])):
        where = f"{path.name}: curves {i + 1}"
        if not isinstance(row, dict) or set(row) != {"table", "env", "label", "link"}:
            raise ValueError(f"{where}: needs exactly table, env, label, link, got {row!r}")
        table = _text(row, "table", where)
        if table not in TABLE_KEYS:
            raise ValueError(f"{where}: field 'table' is {table!r}, not one of {TABLE_KEYS}")
        link = _text(row, "link", where)
        check_links(f"]({link})", f"{where}: field 'link'")
        out.append(Curves(table, _text(row, "env", where), _text(row, "label", where), link))
    return out


def _required(value: float | None) -> float:
    assert value is not None
    return value


def read_sections(directory: Path = SECTIONS_DIR) -> list[tuple[str, str]]:
    """The package sections in :data:`SECTIONS` order; a file not listed there is refused."""
    present = {p.stem for p in directory.glob("*.md")}
    extra, missing = present - set(SECTIONS), set(SECTIONS) - present
    if extra or missing:
        raise ValueError(
            f"{directory}: sections not in SECTIONS: {sorted(extra)}; missing: {sorted(missing)}"
        )
    out = []
    for name in SECTIONS:
        path = directory / f"{name}.md"
        text = path.read_text(encoding="utf-8").strip() + "\n"
        if not text.startswith(f"## {name}\n"):
            raise ValueError(f"{path}: must open with the heading '## {name}'")
        check_links(text, f"sections/{path.name}")
        out.append((name, text))
    return out


# --- rendering ---------------------------------------------------------------------------


def fmt(value: float | None) -> str:
    """A figure as written: no trailing zeros, '–' where there is none."""
    if value is None:
        return "–"
    text = repr(float(value))
    return text.removesuffix(".0")


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"a row has {len(row)} cells, the header {len(header)}: {row}")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def render_where_we_stand(rows: Sequence[StandRow]) -> str:
    body = [
        (r.target, f"**{r.status}**" if r.status == "met" else r.status, r.evidence) for r in rows
    ]
    return markdown_table(("target", "status", "evidence"), body)


def _metric(row: OurRow, metric: str) -> str:
    value: float | None = getattr(row, metric)
    return fmt(value)


def _curves_line(curves: Sequence[Curves], table: str, env: str) -> str:
    links = [f"[{c.label}]({c.link})" for c in curves if c.table == table and c.env == env]
    return f"\nCurves: {', '.join(links)}.\n" if links else ""


def render_paper_table(
    table: PaperTable,
    ours: Sequence[OurRow],
    commands: list[str],
    curves: Sequence[Curves] = (),
) -> str:
    """Per env: the paper's row for each method, our rows for it under it (or "not run");
    our methods the paper has no row for come last. ``commands`` collects the numbered
    commands (shared across the document, so each number is unique)."""
    metrics = table.metrics
    header = (
        "method",
        "who",
        "seeds",
        "budget",
        "at",
        "extensions",
        *(m.upper() for m in metrics),
        "command",
        "source",
    )
    parts = []
    for env in table.envs:
        rows = []
        here = [r for r in ours if r.table == table.key and r.env == env]
        elsewhere = {(r.env, r.method): r.table for r in ours if r.table != table.key}
        paper_methods = [m for e, m, _ in table.rows if e == env]
        for e, method, values in table.rows:
            if e != env:
                continue
            rows.append(
                (method, "paper", *("–",) * 4, *(fmt(values.get(m)) for m in metrics), "–", "–")
            )
            mine = [r for r in here if r.method == method]
            if not mine:
                note = _see(table.key, elsewhere.get((env, method)))
                rows.append((method, "here", *("–",) * 3, note, *("–" for _ in metrics), "–", "–"))
            rows += [_our_cells(r, metrics, commands) for r in mine]
        rows += [_our_cells(r, metrics, commands) for r in here if r.method not in paper_methods]
        parts.append(
            f"#### `{env}`\n\n"
            + markdown_table(header, rows)
            + _curves_line(curves, table.key, env)
        )
    return "\n".join(parts)


def _see(this: str, other: str | None) -> str:
    """Where a method's rows are when this table has none: another table, or nowhere."""
    if other is None:
        return "not run"
    name = "the ablation" if other == "ablation" else f"the {other} table"
    return f"see {name} {'above' if TABLE_KEYS.index(other) < TABLE_KEYS.index(this) else 'below'}"


def _our_cells(row: OurRow, metrics: Sequence[str], commands: list[str]) -> tuple[str, ...]:
    commands.append(row.command)
    return (
        row.method,
        "**here**",
        ",".join(map(str, row.seeds)),
        row.budget,
        row.at,
        row.extensions,
        *(_metric(row, m) for m in metrics),
        f"[{len(commands)}]",
        f"[{Path(row.source).name}]({row.source})",
    )


def render_ablation(
    ours: Sequence[OurRow], commands: list[str], curves: Sequence[Curves] = ()
) -> str:
    rows: list[tuple[str, ...]] = []
    for method in ABLATION_METHODS:
        mine = [r for r in ours if r.table == "ablation" and r.method == method]
        if not mine:
            rows.append((method, "here", *("–",) * 3, "not run", *("–",) * 5))
        rows += [_our_cells(r, ("sr", "cr", "mtsc"), commands) for r in mine]
    header = (
        "method",
        "who",
        "seeds",
        "budget",
        "at",
        "extensions",
        "SR",
        "CR",
        "MTSC",
        "command",
        "source",
    )
    env = "SafeNav/PointGoal-v0"
    return (
        f"#### `{env}`\n\n" + markdown_table(header, rows) + _curves_line(curves, "ablation", env)
    )


HEAD = """\
# Results

<!-- Generated by `uv run python benchmarks/results_doc.py` from docs/results/where_we_stand.toml,
docs/results/paper_rows.toml, safenav_train.paper and docs/results/sections/*.md. Edit those,
not this file; `--check` (run by tests/test_results_doc.py) fails when this file is stale. -->

What works, with which command and how well: the current figures only. How they were found (the
dated investigation sections this document used to hold) is in the journal,
[`journal/README.md`](journal/README.md). SR / CR in % on the env's validation tasks
(PointGoal, SweepGoal: 100; POLAMP: 50), deterministic policy; MTSC in steps with cost per
successful episode. Commands written before the #29 refactor (2026-12-18) use the old
`apps/train.py` flags; [`journal/2026-12-14-results-intro.md`](journal/2026-12-14-results-intro.md)
translates them.

## Where we stand

"""

PAPER_INTRO = """\
## The paper's tables, ours beside them

For each table of the paper (`shared/paper/speis-paper.tex`, figures in
`safenav_train.paper`), in order: the paper's row, then each of our measured runs (one row per
run; *at*: the env step of the figure; *extensions*: what differs from the paper's setting,
e.g. scripted demonstrations). "not run": no run here yet. Every figure is copied from the file
in its *source* column, which names how it was made; the commands are numbered below each
table. Means with confidence intervals over ≥ 3 seeds come from `apps/benchmark.py`'s grids
(`docs/results/benchmark/`), which have not yet been run at a real budget.
"""


ABLATION_INTRO = """\
### The ablation (a figure in the paper, no numbers)

The paper's ablation figure compares the learning curves of SAC, SAC-Lag, SPEIS-noSAFETY and
SPEIS on point (entropy weight 0.2, d = 3, λ0 = 0.5, α = 0.5); it prints no figures, so there is
no paper row. Ours: the four learners in one setting on PointGoal, two seeds each (the evidence
matrix of sessions 2–9, 1-step returns, SPEIS' α 0.05), at each run's last evaluation.

"""


def render(
    stand: Sequence[StandRow],
    ours: Sequence[OurRow],
    sections: Sequence[tuple[str, str]],
    curves: Sequence[Curves] = (),
) -> str:
    commands: list[str] = []
    out = [HEAD, render_where_we_stand(stand), "\n", PAPER_INTRO]
    for table in PAPER_TABLES:
        start = len(commands)
        out.append(f"\n### Table: {table.title}\n\n")
        out.append(render_paper_table(table, ours, commands, curves))
        out.append(_command_list(commands, start))
    start = len(commands)
    out.append("\n" + ABLATION_INTRO)
    out.append(render_ablation(ours, commands, curves))
    out.append(_command_list(commands, start))
    for _, text in sections:
        out.append("\n" + text)
    return "".join(out)


def _command_list(commands: Sequence[str], start: int) -> str:
    if start == len(commands):
        return ""
    items = [f"{i + 1}. `{c}`" for i, c in enumerate(commands) if i >= start]
    return "\nCommands:\n\n" + "\n".join(items) + "\n"


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def check_anchors(text: str) -> None:
    """Every ``](#anchor)`` link in the document names one of its headings."""
    anchors = {slug(h) for h in re.findall(r"^#+ (.+)$", text, flags=re.MULTILINE)}
    for anchor in re.findall(r"\]\(#([^)]+)\)", text):
        if anchor not in anchors:
            raise ValueError(f"docs/RESULTS.md: the link #{anchor} names no heading")


def build() -> str:
    text = render(read_where_we_stand(), read_paper_rows(), read_sections(), read_curves())
    check_anchors(text)
    return text


# --- the journal check -------------------------------------------------------------------

_MOVED = re.compile(r"^<!-- moved: docs/RESULTS\.md@(\w+) lines (\d+)-(\d+) -->\n", re.MULTILINE)


def moved_chunks(journal: Path = JOURNAL) -> list[tuple[str, str, int, int, str]]:
    """Every moved block in the journal: (file, commit, first line, last line, text). A block
    runs from its marker to the next marker or the end of the file."""
    out = []
    for path in sorted(journal.glob("*.md")):
        text = path.read_text(encoding="utf-8")
        marks = list(_MOVED.finditer(text))
        for k, mark in enumerate(marks):
            end = marks[k + 1].start() if k + 1 < len(marks) else len(text)
            first, last = int(mark.group(2)), int(mark.group(3))
            out.append((path.name, mark.group(1), first, last, text[mark.end() : end]))
    return out


def check_journal(old: str, commit: str, journal: Path = JOURNAL) -> list[str]:
    """The problems, if any: each moved block must equal its lines of ``old`` byte for byte, and
    the blocks together must cover every line of ``old`` exactly once."""
    lines = old.splitlines(keepends=True)
    problems = []
    covered = [0] * len(lines)
    for name, rev, first, last, text in moved_chunks(journal):
        if not commit.startswith(rev) and not rev.startswith(commit):
            continue
        if not 1 <= first <= last <= len(lines):
            problems.append(f"{name}: lines {first}-{last} outside the old file's {len(lines)}")
            continue
        if text != "".join(lines[first - 1 : last]):
            problems.append(f"{name}: lines {first}-{last} differ from docs/RESULTS.md@{rev}")
        for i in range(first - 1, last):
            covered[i] += 1
    missing = [i + 1 for i, n in enumerate(covered) if n == 0]
    twice = [i + 1 for i, n in enumerate(covered) if n > 1]
    if missing:
        problems.append(f"{len(missing)} old lines are in no journal file, first {missing[:5]}")
    if twice:
        problems.append(f"{len(twice)} old lines are in two journal blocks, first {twice[:5]}")
    return problems


def git_show(commit: str, path: str = "docs/RESULTS.md") -> str:
    return subprocess.run(
        ["git", "show", f"{commit}:{path}"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout


def _shown(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/RESULTS.md is stale")
    parser.add_argument(
        "--check-journal",
        metavar="COMMIT",
        help="check that docs/RESULTS.md at COMMIT is in docs/journal/, line for line",
    )
    args = parser.parse_args(argv)
    if args.check_journal:
        problems = check_journal(git_show(args.check_journal), args.check_journal)
        for p in problems:
            print(p, file=sys.stderr)
        if not problems:
            n = len(git_show(args.check_journal).splitlines())
            print(f"all {n} lines of docs/RESULTS.md@{args.check_journal} are in docs/journal/")
        return 1 if problems else 0
    text = build()
    if args.check:
        current = OUTPUT.read_text(encoding="utf-8") if OUTPUT.exists() else ""
        if current == text:
            print(f"{_shown(OUTPUT)} is up to date")
            return 0
        diff = difflib.unified_diff(
            current.splitlines(), text.splitlines(), "docs/RESULTS.md", "generated", lineterm=""
        )
        print("\n".join(list(diff)[:40]), file=sys.stderr)
        print(
            "docs/RESULTS.md is stale: run `uv run python benchmarks/results_doc.py`",
            file=sys.stderr,
        )
        return 1
    OUTPUT.write_text(text, encoding="utf-8")
    print(f"wrote {_shown(OUTPUT)} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
