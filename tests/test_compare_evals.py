"""benchmarks/compare_evals.py: step rounding, the matched counts, the table and its errors."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from script_modules import BENCHMARKS, load_script

ce = load_script(BENCHMARKS / "compare_evals.py", "safenav_compare_evals")


def _eval_csv(path: Path, rows: list[tuple[int, float, float]]) -> Path:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["global_step", "updates", "eval/success_rate", "eval/collision_rate"])
        for step, sr, cr in rows:
            w.writerow([step, 0, sr, cr])
    return path


def test_steps_round_to_the_interval_and_rates_become_percent(tmp_path: Path) -> None:
    path = _eval_csv(tmp_path / "eval.csv", [(10002, 0.1, 0.2), (19999, 0.5, 0.04)])
    evals = ce.read_evaluations(tmp_path)  # a run folder works as well as the file
    assert sorted(evals) == [10000, 20000]
    assert evals[20000].sr == pytest.approx(50.0) and evals[20000].cr == pytest.approx(4.0)
    assert ce.read_evaluations(path) == evals


def test_two_evaluations_on_one_step_are_an_error(tmp_path: Path) -> None:
    path = _eval_csv(tmp_path / "eval.csv", [(10002, 0.1, 0.2), (10400, 0.5, 0.0)])
    with pytest.raises(SystemExit, match="line 3.*10400.*10000"):
        ce.read_evaluations(path)
    assert sorted(ce.read_evaluations(path, every=200)) == [10000, 10400]


def test_bad_files_name_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="no eval.csv"):
        ce.read_evaluations(tmp_path)
    (tmp_path / "eval.csv").write_text("global_step,foo\n1,2\n")
    with pytest.raises(SystemExit, match="eval/success_rate"):
        ce.read_evaluations(tmp_path)
    _eval_csv(tmp_path / "eval.csv", [(10000, 0.1, 0.0)])
    with (tmp_path / "eval.csv").open("a") as f:
        f.write("20000,0,oops,0.0\n")
    with pytest.raises(SystemExit, match="line 3.*oops"):
        ce.read_evaluations(tmp_path)
    with pytest.raises(SystemExit, match="--every"):
        ce.read_evaluations(tmp_path, every=0)
    for bad in ("nan", "1.5", "-0.1"):
        _eval_csv(tmp_path / "eval.csv", [(10000, 0.1, 0.0)])
        with (tmp_path / "eval.csv").open("a") as f:
            f.write(f"20000,0,0.5,{bad}\n")
        with pytest.raises(SystemExit, match=f"line 3: eval/collision_rate '{bad}' is not a rate"):
            ce.read_evaluations(tmp_path)


def test_table_steps_off_the_interval_are_an_error(tmp_path: Path) -> None:
    _eval_csv(tmp_path / "eval.csv", [(10000, 0.1, 0.0)])
    with pytest.raises(SystemExit, match=r"--steps \[15000\] are not multiples of --every 10000"):
        ce.main(["table", str(tmp_path), "--steps", "10000", "15000"])


def test_matched_counts_only_common_steps_in_range(tmp_path: Path) -> None:
    a = ce.read_evaluations(
        _eval_csv(tmp_path / "a.csv", [(10000, 0.6, 0.0), (20000, 0.4, 0.1), (30000, 0.5, 0.0)])
    )
    b = ce.read_evaluations(
        _eval_csv(tmp_path / "b.csv", [(10000, 0.5, 0.1), (20000, 0.4, 0.0), (40000, 0.9, 0.0)])
    )
    r = ce.matched(a, b, 0, 10**9)
    assert r.steps == [10000, 20000]
    assert (r.sr_higher, r.sr_equal, r.sr_lower, r.cr_not_higher) == (1, 1, 0, 1)
    assert ce.matched(a, b, 15000, 10**9).steps == [20000]


def test_table_marks_missing_steps_and_target_hits(tmp_path: Path) -> None:
    _eval_csv(tmp_path / "eval.csv", [(10000, 0.72, 0.04), (20000, 0.8, 0.06), (30000, 0.7, 0.0)])
    rows = ce.table_rows([tmp_path], [10000, 50000], 10000, 70.0, 5.0)
    assert rows[2] == f"| {tmp_path} | 72 / 4 | – | 70 / 0 at 30k | 2 of 3 (10k–30k) |"


def test_cli_matched_prints_counts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _eval_csv(tmp_path / "a.csv", [(10000, 0.6, 0.0)])
    _eval_csv(tmp_path / "b.csv", [(10000, 0.5, 0.1)])
    ce.main(["matched", str(tmp_path / "a.csv"), str(tmp_path / "b.csv")])
    out = capsys.readouterr().out
    assert "1 matched evaluations" in out and "higher at 1" in out and "no higher at 1 of 1" in out
    with pytest.raises(SystemExit, match="no evaluation at a common step"):
        ce.main(["matched", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--from", "20000"])


rates = st.integers(0, 50).map(lambda k: k / 50)


@given(st.dictionaries(st.integers(1, 40), st.tuples(rates, rates, rates, rates), max_size=30))
def test_matched_counts_partition_the_common_steps(
    cells: dict[int, tuple[float, float, float, float]],
) -> None:
    a = {
        10000 * k: ce.Evaluation(10000 * k, 100 * sa, 100 * ca)
        for k, (sa, ca, _, _) in cells.items()
    }
    b = {
        10000 * k: ce.Evaluation(10000 * k, 100 * sb, 100 * cb)
        for k, (_, _, sb, cb) in cells.items()
    }
    r = ce.matched(a, b, 0, 10**9)
    assert r.sr_higher + r.sr_equal + r.sr_lower == len(r.steps) == len(cells)
    swapped = ce.matched(b, a, 0, 10**9)
    assert (swapped.sr_higher, swapped.sr_lower) == (r.sr_lower, r.sr_higher)
    assert 0 <= r.cr_not_higher <= len(cells)


def test_pooled_sums_the_pairs_and_means_sr_over_matched_steps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a0 = _eval_csv(tmp_path / "a0.csv", [(10000, 0.6, 0.0), (20000, 0.4, 0.1), (30000, 0.9, 0.0)])
    b0 = _eval_csv(tmp_path / "b0.csv", [(10000, 0.5, 0.1), (20000, 0.4, 0.0)])
    a1 = _eval_csv(tmp_path / "a1.csv", [(10000, 0.2, 0.0)])
    b1 = _eval_csv(tmp_path / "b1.csv", [(10000, 0.8, 0.0)])
    rows = ce.pooled_rows([(a0, b0), (a1, b1)], 10000, 0, 10**9)
    assert rows[2] == f"| {a0} | {b0} | 2 (10k–20k) | 1 / 1 / 0 | 1 of 2 | 50.0 / 45.0 |"
    assert rows[3] == f"| {a1} | {b1} | 1 (10k–10k) | 0 / 0 / 1 | 1 of 1 | 20.0 / 80.0 |"
    # the sum is over the 3 matched evaluations, not a mean of the two pairs' means
    assert rows[4] == "| all 2 pairs | | 3 | 1 / 1 / 1 | 2 of 3 | 40.0 / 56.7 |"
    ce.main(["pooled", "--pair", str(a0), str(b0), "--pair", str(a1), str(b1)])
    assert capsys.readouterr().out.splitlines()[-1] == rows[4]
    with pytest.raises(SystemExit, match=r"--pair .*a1.csv .*b1.csv: no evaluation at a common"):
        ce.main(
            ["pooled", "--pair", str(a0), str(b0), "--pair", str(a1), str(b1), "--from", "15000"]
        )
    with pytest.raises(SystemExit, match="--from 20000 is after --to 10000"):
        ce.main(["pooled", "--pair", str(a0), str(b0), "--from", "20000", "--to", "10000"])
