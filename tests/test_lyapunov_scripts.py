"""benchmarks/lyapunov_controller.py and benchmarks/lyapunov_table.py on the POLAMP car, in
process and tiny: the controller learns in the obstacle-free level with the car's view in
metres, its training record is written, and the table is built from it and loads."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from script_modules import BENCHMARKS, load_script

pytest.importorskip("torch")
pytest.importorskip("safe_sac")

controller = load_script(BENCHMARKS / "lyapunov_controller.py", "safenav_lyapunov_controller")
table = load_script(BENCHMARKS / "lyapunov_table.py", "safenav_lyapunov_table")


def _run(module: object, argv: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["script", *argv])
    module.main()  # type: ignore[attr-defined]


def test_the_polamp_controller_and_its_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from safenav_core.tagged_files import file_sha256

    from planners.lyapunov.controllers import load_lyapunov_controller
    from planners.lyapunov.roa import load_roa_table

    out = tmp_path / "polamp"
    argv = ["--env", "SafeNav/PolampLevel1-v0", "--steps", "400", "--learning-starts", "200"]
    tight = ["--goal-tolerance", "0.5"]
    _run(
        controller, [*argv, *tight, "--envs", "2", "--hidden", "16", "--out", str(out)], monkeypatch
    )
    record = json.loads((out / "training.json").read_text())
    # the family's defaults: the car's subgoal range, episode limit, ε and ub
    assert record["held_out"] == {"min_distance": 1.5, "max_distance": 5.0}
    assert record["episode_steps"] == 60 and record["lie_upper"] == 0.2
    assert record["upper_bound"] == 15.0 and record["env_steps"] == 400
    assert record["env_kwargs"]["goal_tolerance"] == 0.5
    learner = load_lyapunov_controller(out / "controller")
    assert learner.view.position_scale == (20.0, 20.0)  # level 1's 40 m world, in metres
    assert learner.view.dim == 4  # Δx, Δy in the car's frame, v, γ
    with pytest.raises(SystemExit, match="already exists"):
        _run(controller, [*argv, "--out", str(out)], monkeypatch)

    stem = out / "controller"
    _run(table, [str(stem), "--env", "SafeNav/PolampLevel1-v0", "--samples", "12"], monkeypatch)
    roa = load_roa_table(f"{stem}_roa", state_dim=4)
    assert len(roa.levels) == 10
    meta = json.loads(Path(f"{stem}_roa.json").read_text())["meta"]
    assert meta["max_distance"] == 5.0 and meta["steps"] == 100 and meta["margin"] == 12.0
    assert meta["goal_tolerance"] == 0.5  # the controller's, read from its training.json
    # the controller by name and hash, not by the path it was read from
    assert meta["controller"] == stem.name
    assert meta["controller_sha256"] == file_sha256(Path(f"{stem}.safetensors"))
    assert "12 samples" in capsys.readouterr().out


def test_a_family_without_a_robot_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(SystemExit, match="unknown env id 'CartPole-v1'"):
        _run(controller, ["--env", "CartPole-v1", "--out", str(tmp_path / "x")], monkeypatch)
    goal = [
        "--env",
        "SafeNav/PointGoal-v0",
        "--goal-tolerance",
        "0.3",
        "--out",
        str(tmp_path / "y"),
    ]
    with pytest.raises(SystemExit, match="--goal-tolerance is a POLAMP option"):
        _run(controller, goal, monkeypatch)


@pytest.mark.parametrize(
    ("script", "argv", "message"),
    [
        ("controller", ["--goal-tolerance", "-1"], "argument --goal-tolerance: must be a finite"),
        ("controller", ["--goal-tolerance", "nan"], "argument --goal-tolerance: must be a finite"),
        ("controller", ["--steps", "0"], "argument --steps: must be an int > 0, got '0'"),
        ("table", ["stem", "--levels", "0"], "argument --levels: must be an int > 0, got '0'"),
        ("table", ["stem", "--top", "inf"], "argument --top: must be a finite number > 0"),
    ],
)
def test_a_bad_number_is_refused_in_one_line(
    script: str,
    argv: list[str],
    message: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        _run({"controller": controller, "table": table}[script], argv, monkeypatch)
    assert message in capsys.readouterr().err


def test_the_trace_of_a_committed_polamp_task(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from script_modules import ROOT

    trace = load_script(BENCHMARKS / "lyapunov_trace.py", "safenav_lyapunov_trace")
    stem = str(ROOT / "docs" / "results" / "lyapunov" / "polamp" / "controller")
    _run(trace, [stem, "--task", "0"], monkeypatch)
    out = capsys.readouterr().out
    # the committed PolampLevel1-monitor run's task 0: a collision at step 23
    assert "task 0: collision after 23 steps" in out and "| 0 | yes |" in out
    with pytest.raises(SystemExit, match="--task 99: the env has tasks 0..49"):
        _run(trace, [stem, "--task", "99"], monkeypatch)
