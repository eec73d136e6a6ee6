"""In-process smoke test of apps/plan.py with two tasks, and its option checks."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from script_modules import load_app

from planners.report import RESULT_KEYS

plan_app = load_app("plan")


def test_plan_app_writes_the_table_row_and_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plan"
    args = plan_app.Args(env="SafeNav/PolampLevel2-v0", tasks=2, runs=2, plots=1, out=str(out))
    summary = plan_app.main(args)
    record = json.loads((out / "results.json").read_text())
    for key in RESULT_KEYS:
        assert record[key] == summary[key]
    assert record["tasks"] == 2 and record["runs"] == 2 and record["planned_sr"] == 100.0
    assert record["paper"]["pt_median_s"] == 51.4  # the paper's level-2 row sits beside ours
    assert record["settings"]["planner"]["planner"] == "rrt-dubins"
    assert (out / "task_000_run_0.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "| rrt-dubins (here) |" in printed and "| rrt-dubins (paper) |" in printed


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"env": "SafeNav/PointGoal-v0"}, "not a POLAMP env"),
        ({"env": "this:X"}, "not a POLAMP env"),
        ({"runs": 0}, "--runs"),
        ({"tasks": 0}, "--tasks"),
        ({"plots": -1}, "--plots"),
        ({"seed": -3}, "--seed"),
    ],
)
def test_bad_options_are_refused_before_any_folder_is_made(
    tmp_path: Path, change: dict[str, object], message: str
) -> None:
    out = tmp_path / "never"
    args = dataclasses.replace(plan_app.Args(out=str(out)), **change)
    with pytest.raises(ValueError, match=message):
        plan_app.main(args)
    assert not out.exists()


def test_an_existing_or_impossible_out_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="already exists"):
        plan_app.main(plan_app.Args(out=str(tmp_path)))
    with pytest.raises(ValueError, match="is a file"):
        plan_app.main(plan_app.Args(out=str(tmp_path / "file" / "sub")))
