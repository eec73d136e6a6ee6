"""benchmarks/results_doc.py: docs/RESULTS.md is what its sources generate, the journal holds
the old hand-written document line for line, and bad sources are refused by file, row and field."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from script_modules import BENCHMARKS, ROOT, load_script

rd = load_script(BENCHMARKS / "results_doc.py", "safenav_results_doc")

OLD_COMMIT = "fca8833"
"""The commit whose hand-written docs/RESULTS.md moved to docs/journal/."""


def test_results_md_is_what_the_sources_generate() -> None:
    assert rd.main(["--check"]) == 0, "run `uv run python benchmarks/results_doc.py`"


def test_check_fails_on_a_stale_document(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    stale = tmp_path / "RESULTS.md"
    stale.write_text(rd.build().replace("| **met** |", "| not met |", 1), encoding="utf-8")
    monkeypatch.setattr(rd, "OUTPUT", stale)
    assert rd.main(["--check"]) == 1
    stale.unlink()
    assert rd.main(["--check"]) == 1  # a missing document is stale too


def test_generator_imports_neither_ray_nor_torch() -> None:
    code = (
        "import runpy, sys; sys.argv = ['results_doc.py', '--check']\n"
        "try:\n    runpy.run_path('benchmarks/results_doc.py', run_name='__main__')\n"
        "except SystemExit as e:\n    assert e.code == 0, e.code\n"
        "bad = [m for m in ('torch', 'ray') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def test_every_paper_row_and_every_measured_row_is_in_the_document() -> None:
    text = (ROOT / "docs" / "RESULTS.md").read_text(encoding="utf-8")
    n_paper = sum(len(t.rows) for t in rd.PAPER_TABLES)
    assert text.count("| paper |") == n_paper
    ours = rd.read_paper_rows()
    assert text.count("| **here** |") == len(ours)
    for row in ours:
        assert f"`{row.command}`" in text
    # every method of the paper's DoggoGoal rows that has no measured row here says "not run"
    doggo = text.split("#### `SafeNav/DoggoGoal-v0`")[1].split("####")[0]
    paper = {m for (env, m) in _paper_keys("safety-gym") if env == "SafeNav/DoggoGoal-v0"}
    measured = {r.method for r in ours if r.env == "SafeNav/DoggoGoal-v0"}
    assert paper - measured, "a DoggoGoal method without a run is needed for this check"
    assert doggo.count("| here | – | – | – | not run |") == len(paper - measured)
    assert doggo.count("| **here** |") == sum(r.env == "SafeNav/DoggoGoal-v0" for r in ours)


def _paper_keys(table: str) -> list[tuple[str, str]]:
    (t,) = [t for t in rd.PAPER_TABLES if t.key == table]
    return [(env, method) for env, method, _ in t.rows]


def _old_document() -> str:
    try:
        text: str = rd.git_show(OLD_COMMIT)
        return text
    except (subprocess.CalledProcessError, FileNotFoundError):
        pytest.skip(f"commit {OLD_COMMIT} is not in this clone (shallow?)")


def test_the_journal_holds_every_line_of_the_old_document() -> None:
    old = _old_document()
    assert rd.check_journal(old, OLD_COMMIT) == []
    journal = "".join(p.read_text(encoding="utf-8") for p in rd.JOURNAL.glob("*.md"))
    for line in old.splitlines():
        assert line in journal


def _journal(tmp_path: Path, blocks: dict[str, str]) -> Path:
    folder = tmp_path / "journal"
    folder.mkdir(parents=True)
    for name, text in blocks.items():
        (folder / name).write_text(text, encoding="utf-8")
    return folder


OLD = "# Results\n\n### one\nx\n\n### two\ny\n"


def test_check_journal_passes_on_an_exact_move(tmp_path: Path) -> None:
    folder = _journal(
        tmp_path,
        {
            "a.md": "# A\n\nintro\n\n<!-- moved: docs/RESULTS.md@abc123 lines 1-4 -->\n"
            "# Results\n\n### one\nx\n",
            "b.md": "# B\n<!-- moved: docs/RESULTS.md@abc123 lines 5-7 -->\n\n### two\ny\n",
            "c.md": "# a note with no moved block\n",
        },
    )
    assert rd.check_journal(OLD, "abc123", folder) == []


def test_check_journal_finds_an_edit_a_gap_and_an_overlap(tmp_path: Path) -> None:
    edited = _journal(
        tmp_path / "e",
        {"a.md": "<!-- moved: docs/RESULTS.md@abc123 lines 1-7 -->\n" + OLD.replace("x", "X")},
    )
    assert any("differ" in p for p in rd.check_journal(OLD, "abc123", edited))
    gap = _journal(
        tmp_path / "g",
        {"a.md": "<!-- moved: docs/RESULTS.md@abc123 lines 1-4 -->\n# Results\n\n### one\nx\n"},
    )
    assert any("in no journal file, first [5" in p for p in rd.check_journal(OLD, "abc123", gap))
    both = _journal(
        tmp_path / "o",
        {
            "a.md": "<!-- moved: docs/RESULTS.md@abc123 lines 1-7 -->\n" + OLD,
            "b.md": "<!-- moved: docs/RESULTS.md@abc123 lines 6-7 -->\n### two\ny\n",
        },
    )
    assert any("two journal blocks" in p for p in rd.check_journal(OLD, "abc123", both))
    beyond = _journal(
        tmp_path / "b", {"a.md": "<!-- moved: docs/RESULTS.md@abc123 lines 1-9 -->\n" + OLD}
    )
    assert any("outside" in p for p in rd.check_journal(OLD, "abc123", beyond))


def _stand(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "where_we_stand.toml"
    path.write_text(body, encoding="utf-8")
    return path


GOOD_STAND = 'target = "t"\nstatus = "met"\nevidence = "[journal](journal/README.md)"\n'


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("", "needs one or more [[row]]"),
        ("[[row]\n", "not valid TOML"),
        ("[[row]]\n" + GOOD_STAND.replace('"met"', '"done"'), "field 'status' is 'done'"),
        ("[[row]]\n" + GOOD_STAND.replace('"t"', '"' + "x" * 200 + '"'), "is a paragraph"),
        ("[[row]]\n" + GOOD_STAND.replace('"t"', '"a | b"'), "no '|'"),
        ("[[row]]\n" + GOOD_STAND.replace('"t"', '"a\\nb"'), "no line breaks"),
        (
            "[[row]]\n" + GOOD_STAND.replace("[journal](journal/README.md)", "see the journal"),
            "needs a Markdown link",
        ),
        (
            "[[row]]\n" + GOOD_STAND.replace("README.md", "nothing.md"),
            "'journal/nothing.md' does not exist",
        ),
        ("[[row]]\n" + GOOD_STAND + "colour = 1\n", "unknown fields ['colour']"),
        ("[[row]]\n" + GOOD_STAND.replace('target = "t"\n', ""), "field 'target' must be a string"),
    ],
)
def test_a_bad_where_we_stand_row_is_refused(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(ValueError, match="where_we_stand.toml") as err:
        rd.read_where_we_stand(_stand(tmp_path, body))
    assert message in str(err.value)


GOOD_ROW = """[[row]]
table = "polamp"
env = "SafeNav/PolampLevel1-v0"
method = "speis"
seeds = [0, 1]
at = "100k"
budget = "500k"
extensions = "none"
sr = 90
cr = 2.5
command = "uv run apps/train.py"
source = "journal/README.md"
"""


def test_a_good_paper_row_reads(tmp_path: Path) -> None:
    path = tmp_path / "rows.toml"
    path.write_text(GOOD_ROW, encoding="utf-8")
    (row,) = rd.read_paper_rows(path)
    assert (row.seeds, row.sr, row.cr, row.mtsc) == ((0, 1), 90.0, 2.5, None)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('table = "polamp"', 'table = "atari"', "field 'table' is 'atari'"),
        (
            'env = "SafeNav/PolampLevel1-v0"',
            'env = "SafeNav/CarGoal-v0"',
            "not an env of table 'polamp'",
        ),
        ("seeds = [0, 1]", "seeds = []", "field 'seeds'"),
        ("seeds = [0, 1]", "seeds = [-1]", "field 'seeds'"),
        ("sr = 90", 'sr = "90"', "field 'sr' must be a number"),
        ("cr = 2.5", "cr = -1", "field 'cr' must be a number ≥ 0"),
        ('budget = "500k"\n', "", "field 'budget' must be a string"),
        ('source = "journal/README.md"', 'source = "journal/gone.md"', "does not exist"),
        ('command = "uv run apps/train.py"', 'command = "`uv run`"', "without backticks"),
        ("sr = 90", "sr = 90\nsuccess = 1", "unknown fields ['success']"),
    ],
)
def test_a_bad_paper_row_is_refused(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert old in GOOD_ROW
    path = tmp_path / "rows.toml"
    path.write_text(GOOD_ROW.replace(old, new), encoding="utf-8")
    with pytest.raises(ValueError, match="rows.toml: row 1") as err:
        rd.read_paper_rows(path)
    assert message in str(err.value)


def _sections(tmp_path: Path, names: tuple[str, ...], heading: str = "## {}") -> Path:
    folder = tmp_path / "sections"
    folder.mkdir(parents=True)
    for name in names:
        (folder / f"{name}.md").write_text(heading.format(name) + "\n\ntext\n", encoding="utf-8")
    return folder


def test_sections_are_read_in_order_and_strays_are_refused(tmp_path: Path) -> None:
    names = tuple(reversed(rd.SECTIONS))
    read = rd.read_sections(_sections(tmp_path / "ok", names))
    assert [name for name, _ in read] == list(rd.SECTIONS)
    with pytest.raises(ValueError, match=r"sections not in SECTIONS: \['extra'\]"):
        rd.read_sections(_sections(tmp_path / "extra", (*names, "extra")))
    with pytest.raises(ValueError, match=r"missing: \['cpo'\]"):
        rd.read_sections(_sections(tmp_path / "missing", tuple(n for n in names if n != "cpo")))
    with pytest.raises(ValueError, match="must open with the heading '## safe-sac'"):
        rd.read_sections(_sections(tmp_path / "heading", names, "# {}"))


def test_a_link_to_a_missing_heading_is_refused() -> None:
    rd.check_anchors("## Where we stand\n\n[x](#where-we-stand)\n")
    with pytest.raises(ValueError, match="#nowhere names no heading"):
        rd.check_anchors("## Where we stand\n\n[x](#nowhere)\n")


cells = st.text(
    st.characters(codec="utf-8", exclude_characters="|\n\r"),
    min_size=1,
    max_size=rd.MAX_CELL,
).filter(lambda s: bool(s.strip()) and s.splitlines() == [s])


@given(st.lists(st.lists(cells, min_size=3, max_size=3), max_size=6))
def test_a_table_has_one_line_per_row_and_one_cell_per_column(rows: list[list[str]]) -> None:
    for row in rows:
        for cell in row:
            assert rd.check_cell(cell, "test") == cell
    lines = rd.markdown_table(("a", "b", "c"), rows).splitlines()
    assert len(lines) == len(rows) + 2
    assert all(line.count("|") == 4 for line in lines)


@given(cells, st.sampled_from(["|", "\n", "\r", "\x1e", "\u2028"]))
def test_a_cell_with_a_pipe_or_a_line_break_is_refused(cell: str, bad: str) -> None:
    with pytest.raises(ValueError, match="test: a table cell"):
        rd.check_cell(cell + bad, "test")


@given(st.floats(min_value=0, max_value=1e6, allow_nan=False))
def test_a_figure_is_printed_exactly(value: float) -> None:
    assert float(rd.fmt(value)) == value
    assert not rd.fmt(value).endswith(".0")


def test_every_journal_file_is_in_the_journal_index() -> None:
    index = (rd.JOURNAL / "README.md").read_text(encoding="utf-8")
    linked = set(re.findall(r"\]\(([^)/#]+\.md)\)", index))
    files = {p.name for p in rd.JOURNAL.glob("*.md")} - {"README.md"}
    assert files - linked == set(), "add a line for each to docs/journal/README.md"
    assert linked - files == set(), "docs/journal/README.md links files that do not exist"
