"""``apps/train.py --seeds``: several seeds in one process, one ordinary run folder per seed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from script_modules import load_app

pytest.importorskip("tyro")
pytest.importorskip("safenav_envs")

import safenav_train
from safenav_train import Resume

train_app = load_app("train")
TINY = [
    "--env", "SafeNav/SweepGoal-v0", "--total-env-steps", "600", "--learning-starts", "200",
    "--num-envs", "2", "--learner.hidden-sizes", "16", "16", "--learner.batch-size", "16",
    "--eval-interval", "400", "--eval-max-tasks", "2", "--checkpoint-interval", "400",
    "--no-tensorboard", "--no-progress-bar",
]  # fmt: skip


def _quiet(_: str) -> None:
    pass


@pytest.mark.parametrize(
    ("seeds", "needles"),
    [
        ([], ["--seeds needs at least one seed"]),
        (["1", "2", "1"], ["--seeds", "distinct", "got 1 more than once"]),
        (["0", "-3"], ["--seeds", "got -3"]),
    ],
)
def test_bad_seeds_are_refused_naming_the_field_and_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], seeds: list[str], needles: list[str]
) -> None:
    argv = ["sac-lag", *TINY, "--runs-dir", str(tmp_path), "--seeds", *seeds]
    with pytest.raises(SystemExit) as stop:
        train_app.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, err
    assert not any(tmp_path.iterdir())  # refused before any folder was made


def test_seeds_of_an_algorithm_without_seed_batching_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["cpo", "--env", "SafeNav/SweepGoal-v0", "--total-env-steps", "600"]
    with pytest.raises(SystemExit):
        train_app.main([*argv, "--runs-dir", str(tmp_path), "--seeds", "0", "1"])
    assert (
        "--seeds 0 1: seed-batched training supports sac, sac-lag, sac-ncmp, speis, "
        "speis-nosafety, not cpo"
    ) in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_sac_ncmp_seeds_train_in_one_process(tmp_path: Path) -> None:
    argv = [
        "sac-ncmp", "--env", "SafeNav/PolampLevel1-v0", "--total-env-steps", "400",
        "--learning-starts", "200", "--num-envs", "2", "--learner.hidden-sizes", "16", "16",
        "--learner.batch-size", "16", "--learner.check-samples", "4", "--eval-interval", "400",
        "--eval-max-tasks", "2", "--checkpoint-interval", "400", "--no-tensorboard",
        "--no-progress-bar", "--runs-dir", str(tmp_path), "--seeds", "5", "6",
    ]  # fmt: skip
    outcomes = safenav_train.train_seeds(train_app.parse(argv), print_fn=_quiet)
    for outcome, seed in zip(outcomes, (5, 6), strict=True):
        config = json.loads((outcome.run_dir / "config.json").read_text())
        assert config["algo"] == "sac_ncmp" and config["trainer"]["seed"] == seed
        progress = (outcome.run_dir / "progress.csv").read_text().splitlines()
        assert "train/hinge_active" in progress[0] and len(progress) > 1


def _files(run: Path) -> set[str]:
    """The run folder's file names, with the checkpoints' step numbers left out."""
    return {re.sub(r"step_\d+", "step_N", str(p.relative_to(run))) for p in run.rglob("*")}


def test_seeds_write_ordinary_run_folders_that_resume_together(tmp_path: Path) -> None:
    single = safenav_train.train(
        train_app.parse(["sac-lag", *TINY, "--runs-dir", str(tmp_path / "one"), "--seeds", "7"]),
        print_fn=_quiet,
    )
    assert json.loads((single.run_dir / "config.json").read_text())["trainer"]["seed"] == 7
    cmd = train_app.parse(
        ["sac-lag", *TINY, "--runs-dir", str(tmp_path / "many"), "--seeds", "3", "4"]
    )
    outcomes = safenav_train.train_seeds(cmd, print_fn=_quiet)
    assert [
        json.loads((o.run_dir / "config.json").read_text())["trainer"]["seed"] for o in outcomes
    ] == [3, 4]
    for outcome in outcomes:
        assert _files(outcome.run_dir) == _files(single.run_dir)
    first, second = (o.run_dir for o in outcomes)
    resumed = safenav_train.resume_seeds(
        Resume(str(first), total_env_steps=1000, progress_bar=False, seed_runs=(str(second),)),
        print_fn=_quiet,
    )
    assert [r.run_dir for r in resumed] == [first, second]
    assert all(int(r.checkpoint.name.removeprefix("step_")) >= 1000 for r in resumed)
    with pytest.raises(ValueError, match="--seed-runs: every run folder must be named once"):
        safenav_train.resume_seeds(Resume(str(first), seed_runs=(str(first),)), print_fn=_quiet)


def test_speis_seeds_train_in_one_process_into_ordinary_run_folders(tmp_path: Path) -> None:
    algo = "speis"  # SPEIS-noSAFETY's batch: packages/speis/tests/test_seed_batch.py
    cmd = train_app.parse([algo, *TINY, "--runs-dir", str(tmp_path / "many"), "--seeds", "3", "4"])
    outcomes = safenav_train.train_seeds(cmd, print_fn=_quiet)
    single = safenav_train.train(
        train_app.parse([algo, *TINY, "--runs-dir", str(tmp_path / "one"), "--seed", "3"]),
        print_fn=_quiet,
    )
    for outcome in outcomes:
        assert _files(outcome.run_dir) == _files(single.run_dir)
        config = json.loads((outcome.run_dir / "config.json").read_text())
        assert config["algo"] == "speis" and config["learner"]["safety"] == (algo == "speis")
    # seed 3 trained beside seed 4 is seed 3 trained alone, up to float rounding
    together = (outcomes[0].run_dir / "eval.csv").read_text().splitlines()
    alone = (single.run_dir / "eval.csv").read_text().splitlines()
    # the same evaluations (here to the digit: the batched arithmetic's rounding has not yet
    # moved an episode in 600 steps; over longer runs the figures may drift apart)
    assert [r.split(",")[0] for r in together] == [r.split(",")[0] for r in alone]
    assert together[:2] == alone[:2]
    resumed = safenav_train.resume(
        Resume(str(outcomes[1].run_dir), total_env_steps=800, progress_bar=False),
        print_fn=_quiet,
    )
    assert int(resumed.checkpoint.name.removeprefix("step_")) >= 800


def test_the_ctrl_c_line_of_several_seeds_resumes_them_together(tmp_path: Path) -> None:
    from safe_sac.seed_trainer import SeedsInterrupted
    from safe_sac.trainer import TrainingInterrupted

    stops = [
        TrainingInterrupted(tmp_path / f"run{s}", 100 + s, 600, tmp_path / f"run{s}" / "ck")
        for s in range(3)
    ]
    line = safenav_train.interrupted_line(SeedsInterrupted(stops))
    assert line.endswith(
        f"resume {tmp_path / 'run0'} --total-env-steps 600 --seed-runs "
        f"{tmp_path / 'run1'} {tmp_path / 'run2'}"
    )
