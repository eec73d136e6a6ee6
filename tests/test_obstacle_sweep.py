"""benchmarks/obstacle_sweep.py: a trained run and Lyapunov-RRT on the Goal task with other
hazard counts, its files and its refusals."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from script_modules import BENCHMARKS, ROOT, load_app, load_script

pytest.importorskip("tyro")
pytest.importorskip("speis")

import safenav_train

sweep = load_script(BENCHMARKS / "obstacle_sweep.py", "safenav_obstacle_sweep")
CONTROLLER = ROOT / "docs" / "results" / "lyapunov" / "point" / "controller"


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    cmd = load_app("train").parse(
        [
            "speis", "--env", "SafeNav/SweepGoal-v0", "--total-env-steps", "300",
            "--learning-starts", "200", "--num-envs", "2", "--learner.hidden-sizes", "16", "16",
            "--learner.batch-size", "16", "--learner.subgoal.hidden-sizes", "16", "16",
            "--learner.prior-samples", "2", "--eval-interval", "0", "--checkpoint-interval",
            "300", "--no-tensorboard", "--no-progress-bar", "--runs-dir", str(out),
        ]
    )  # fmt: skip
    return safenav_train.train(cmd, print_fn=lambda _: None).run_dir


def test_a_run_is_evaluated_at_every_count_and_written(sweep_run: Path, tmp_path: Path) -> None:
    args = sweep.Args(
        runs=(str(sweep_run),), env="SafeNav/SweepGoal-v0", counts=(1, 3), max_tasks=2,
        out=str(tmp_path / "out"),
    )  # fmt: skip
    rows = sweep.main(args, "the command")
    assert [(r["method"], r["num_hazards"], r["tasks"]) for r in rows] == [
        ("speis", 1, 2),
        ("speis", 3, 2),
    ]
    with open(tmp_path / "out" / "sweep.csv") as f:
        written = list(csv.DictReader(f))
    assert [int(r["num_hazards"]) for r in written] == [1, 3]
    assert tuple(written[0]) == sweep.COLUMNS
    text = (tmp_path / "out" / "sweep.md").read_text()
    assert text.startswith("`the command`") and text.count("| speis (") == 2
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 10_000


@pytest.mark.skipif(not Path(f"{CONTROLLER}.safetensors").is_file(), reason="no controller")
def test_lyapunov_rrt_rows_with_the_monitor_off(tmp_path: Path) -> None:
    pytest.importorskip("ompl")
    args = sweep.Args(
        controller=str(CONTROLLER), counts=(2,), max_tasks=1, lyapunov_settings=("no-monitor",),
        out=str(tmp_path / "out"),
    )  # fmt: skip
    (row,) = sweep.main(args, "cmd")
    assert row["method"] == "lyapunov-rrt-no-monitor" and row["tasks"] == 1
    assert row["sr"] + row["cr"] <= 100.0


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({}, "nothing to evaluate"),
        (
            {"controller": str(CONTROLLER), "env": "SafeNav/PolampLevel1-v0"},
            "--env: 'SafeNav/PolampLevel1-v0' is not a Goal task",
        ),
        ({"runs": ("/no/such/run",)}, "'/no/such/run' is not a run folder"),
        ({"controller": "/no/ctl"}, "'/no/ctl.safetensors' does not exist"),
        ({"controller": str(CONTROLLER), "counts": (2, 0)}, "every count must be >= 1, got 0"),
        ({"controller": str(CONTROLLER), "counts": ()}, "--counts names no hazard count"),
        ({"controller": str(CONTROLLER), "max_tasks": 0}, "--max-tasks must be >= 1, got 0"),
    ],
)
def test_bad_input_is_refused_by_name(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(SystemExit, match=needle):
        sweep.main(sweep.Args(**kwargs), "cmd")  # type: ignore[arg-type]


def test_a_run_of_another_env_is_refused(sweep_run: Path) -> None:
    with pytest.raises(SystemExit, match="was trained on SafeNav/SweepGoal-v0, not SafeNav/Point"):
        sweep.main(sweep.Args(runs=(str(sweep_run),)), "cmd")


def test_a_second_command_keeps_the_rows_and_measures_only_the_new_ones(
    sweep_run: Path, tmp_path: Path
) -> None:
    out = str(tmp_path / "out")
    kw: dict[str, object] = {"runs": (str(sweep_run),), "env": "SafeNav/SweepGoal-v0", "out": out}
    (first,) = sweep.main(sweep.Args(counts=(1,), max_tasks=2, **kw), "first")  # type: ignore[arg-type]
    rows = sweep.main(sweep.Args(counts=(1, 2), max_tasks=2, **kw), "second")  # type: ignore[arg-type]
    assert [r["num_hazards"] for r in rows] == [1, 2]
    assert (rows[0]["wall_s"], rows[0]["sr"]) == (
        first["wall_s"],
        first["sr"],
    )  # not measured again
    assert (
        "(1 of the rows kept from an earlier command" in (tmp_path / "out" / "sweep.md").read_text()
    )
    with pytest.raises(SystemExit, match="max_tasks '2', this command asks for '3'"):
        sweep.main(sweep.Args(counts=(1,), max_tasks=3, **kw), "third")  # type: ignore[arg-type]


def test_a_foreign_csv_in_out_is_refused(tmp_path: Path) -> None:
    (tmp_path / "sweep.csv").write_text("a,b\n1,2\n")
    args = sweep.Args(controller=str(CONTROLLER), out=str(tmp_path))
    with pytest.raises(SystemExit, match="not a sweep of this script"):
        sweep.main(args, "cmd")
