"""In-process tests of apps/train.py and apps/eval.py (the CLI, over safenav_train) with tiny
budgets, and of the benchmark scripts that the docs quote."""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import json
import shutil
import sys
from datetime import datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from script_modules import load_app

pytest.importorskip("tyro")
pytest.importorskip("safenav_envs")
pytest.importorskip("speis")

import safenav_train
from safenav_train import EvalOptions, Resume, goal_frame_spec

train_app = load_app("train")
ENV = "SafeNav/SweepGoal-v0"
TINY = [
    "--env", ENV, "--total-env-steps", "600", "--learning-starts", "200", "--num-envs", "2",
    "--learner.hidden-sizes", "16", "16", "--learner.batch-size", "16", "--eval-interval", "400",
    "--eval-max-tasks", "2", "--checkpoint-interval", "400", "--no-tensorboard",
    "--no-progress-bar",
]  # fmt: skip
"""Tiny options every algorithm has."""
TINY_SPEIS = ["--learner.subgoal.hidden-sizes", "16", "16", "--learner.prior-samples", "2"]


def _quiet(_: str) -> None:
    pass


def _train(out: Path, algo: str, *flags: str, print_fn: Any = _quiet) -> safenav_train.TrainOutcome:
    extra = TINY_SPEIS if algo.startswith("speis") else []
    cmd = train_app.parse([algo, *TINY, *extra, "--runs-dir", str(out), *flags])
    return safenav_train.train(cmd, print_fn=print_fn)


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    """The command line is refused with exit status 2 and a message holding every needle."""
    with pytest.raises(SystemExit) as stop:
        train_app.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    for needle in needles:
        assert needle in err, err


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("runs")
    lines: list[str] = []
    outcome = _train(out, "speis", print_fn=lines.append)
    return outcome, "\n".join(lines)


def test_no_arguments_is_the_embedded_default_and_its_values_are_visible(
    capsys: pytest.CaptureFixture[str],
) -> None:
    default = safenav_train.train_defaults("speis", safenav_train.DEFAULT_ENV)
    assert train_app.parse([]) == default
    assert (default.run.env, default.run.preset) == (ENV, "safety-gym/authors-code")
    assert (default.trainer.total_env_steps, default.trainer.learning_starts) == (70_000, 5_000)
    assert (default.learner.actor_lr, default.learner.hidden_sizes) == (3e-4, (64, 64))
    assert default.learner.subgoal.hidden_sizes == (64, 64)
    # options without a subcommand are speis'
    short = train_app.parse(["--total-env-steps", "3000"])
    assert short == dataclasses.replace(
        default, trainer=dataclasses.replace(default.trainer, total_env_steps=3000)
    )
    # the help shows the preset's values of the env it names
    with pytest.raises(SystemExit):
        train_app.parse(["speis", "--env", "SafeNav/PolampLevel1-v0", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: polamp/authors-code)" in text and "(default: 1.76)" in text, text


def test_a_recipe_is_the_training_its_flags_spell_out() -> None:
    """``--preset polamp-level1/demos`` (a recipe of docs/RESULTS.md) picks speis, its env and
    the same configs as the flags of the seventeenth session's command; other flags still
    apply on top of it."""
    spelled = train_app.parse(
        [
            "speis", "--env", "SafeNav/PolampLevel1-v0", "--learner.hidden-sizes", "128", "128",
            "--learner.subgoal.hidden-sizes", "128", "128", "--learner.goal-frame", "env",
            "--collision-cost", "100", "--learning-starts", "20000", "--learner.n-step", "5",
            "--learner.alpha", "0.05", "--demo-episodes", "500", "--total-env-steps", "500000",
        ]
    )  # fmt: skip
    recipe = train_app.parse(["--preset", "polamp-level1/demos"])
    assert recipe.learner == spelled.learner and recipe.trainer == spelled.trainer
    assert recipe.run == dataclasses.replace(spelled.run, preset="polamp-level1/demos")
    seeded = train_app.parse(["--preset", "polamp-level2/demos", "--seed", "2"])
    assert (seeded.run.env, seeded.trainer.seed, seeded.run.demo_speed) == (
        "SafeNav/PolampLevel2-v0",
        2,
        2.0,
    )
    assert (
        seeded.learner.entropy_target == 0.0
        and seeded.trainer.env_name == "SafeNav-PolampLevel2-v0"
    )
    with pytest.raises(ValueError, match="'polamp-level1/demos' is a recipe for speis, not 'sac'"):
        train_app.parse(["sac", "--preset", "polamp-level1/demos"])


@pytest.mark.parametrize("algo", ["speis", "speis-nosafety", "sac", "sac-lag", "sac-ncmp"])
def test_every_algo_builds_its_learner(algo: str) -> None:
    cmd = train_app.parse([algo, "--env", "SafeNav/PolampLevel1-v0"])
    learner = safenav_train.ALGOS[algo].learner
    tags = {"speis": "speis", "speis-nosafety": "speis", "sac": "sac", "sac-lag": "sac_lag"}
    tags["sac-ncmp"] = "sac_ncmp"
    assert learner.algo == tags[algo] and safenav_train.algo_of(cmd.learner) == algo
    if algo.startswith("speis"):
        assert cmd.run.preset == "polamp/authors-code"
        assert cmd.learner.safety is (algo == "speis")
        assert cmd.learner.alpha == 1.76  # the KL weight of the authors' POLAMP code
    else:
        assert cmd.run.preset is None
        assert cmd.learner.alpha == 0.2  # SAC's entropy weight


def test_sac_ncmp_trains_on_polamp_with_the_check_resumes_and_evaluates(tmp_path: Path) -> None:
    polamp = ["--env", "SafeNav/PolampLevel1-v0", *TINY[2:], "--learner.check-samples", "8"]
    cmd = train_app.parse(["sac-ncmp", *polamp, "--runs-dir", str(tmp_path)])
    assert cmd.learner.risk_signal == "fraction" and cmd.learner.check_samples == 8
    outcome = safenav_train.train(cmd, print_fn=_quiet)
    header = outcome.metrics_csv.with_name("progress.csv").read_text().splitlines()[0]
    assert "train/risk" in header and "train/step_risk" in header
    config = json.loads((outcome.run_dir / "config.json").read_text())
    assert config["algo"] == "sac_ncmp" and config["learner"]["risk_signal"] == "fraction"
    resumed = safenav_train.resume(
        Resume(str(outcome.run_dir), total_env_steps=800, progress_bar=False), print_fn=_quiet
    )
    assert int(resumed.checkpoint.name.removeprefix("step_")) >= 800
    result = safenav_train.evaluate_run(
        EvalOptions(str(outcome.run_dir), max_tasks=2, plots=0), print_fn=_quiet
    )
    assert "sac_ncmp" in result.table


def test_sac_ncmp_recipe_stores_a_collision_as_risk_one() -> None:
    cmd = train_app.parse(["--preset", "polamp-level1/sac-ncmp-demos", "--seed", "1"])
    assert safenav_train.algo_of(cmd.learner) == "sac-ncmp"
    assert (cmd.run.env, cmd.run.demo_episodes, cmd.trainer.collision_cost) == (
        "SafeNav/PolampLevel1-v0",
        500,
        1.0,
    )
    assert cmd.learner.risk_signal == "fraction" and cmd.learner.goal_frame is not None
    assert cmd.learner.risk_bound == 0.3 and cmd.learner.check_samples == 32


def test_sac_ncmp_check_is_refused_off_polamp(tmp_path: Path) -> None:
    cmd = train_app.parse(["sac-ncmp", *TINY, "--runs-dir", str(tmp_path)])
    assert cmd.learner.risk_signal == "env_cost"  # the MuJoCo tasks have no one-step model
    bad = dataclasses.replace(cmd, learner=dataclasses.replace(cmd.learner, risk_signal="fraction"))
    with pytest.raises(ValueError, match="--learner.risk-signal 'fraction'.*POLAMP"):
        safenav_train.train(bad, print_fn=_quiet)


def test_cpo_trains_resumes_and_evaluates_through_the_apps(tmp_path: Path) -> None:
    tiny = [
        "--env", "SafeNav/PointGoal-v0", "--total-env-steps", "400", "--epoch-env-steps", "200",
        "--num-envs", "2", "--learner.hidden-sizes", "8", "--learner.critic-epochs", "1",
        "--eval-interval", "400", "--eval-max-tasks", "2", "--checkpoint-interval", "200",
        "--no-tensorboard", "--no-progress-bar", "--runs-dir", str(tmp_path),
    ]  # fmt: skip
    cmd = train_app.parse(["cpo", *tiny])
    assert cmd.run.reward == "dense" and cmd.trainer.learning_starts == 0
    outcome = safenav_train.train(cmd, print_fn=_quiet)
    meta = json.loads((outcome.run_dir / "config.json").read_text())["app"]
    assert (meta["algo"], meta["reward"]) == ("cpo", "dense")
    resumed = safenav_train.resume(
        Resume(str(outcome.run_dir), total_env_steps=600, progress_bar=False), print_fn=_quiet
    )
    assert int(resumed.checkpoint.name.removeprefix("step_")) >= 600
    result = safenav_train.evaluate_run(
        EvalOptions(path=str(outcome.run_dir), max_tasks=2, plots=1, out=str(tmp_path / "e")),
        print_fn=_quiet,
    )
    assert "| cpo (step_" in result.table and len(result.plots) == 1
    assert "| 25 |" in result.table  # CPO's cost limit d, next to the mean cost


def test_cpo_takes_the_envs_goal_frame_and_tanh_from_the_command_line() -> None:
    cmd = train_app.parse(["cpo", "--env", "SafeNav/CarGoal-v0", "--learner.goal-frame", "env"])
    assert cmd.learner.goal_frame == goal_frame_spec("SafeNav/CarGoal-v0")
    assert cmd.learner.activation == "relu"  # the default: ReLU (OmniSafe: tanh)
    cmd = train_app.parse(["cpo", "--learner.activation", "tanh"])
    assert cmd.learner.activation == "tanh" and cmd.learner.goal_frame is None


def test_train_writes_the_run_folder_and_prints_table_and_paths(trained) -> None:  # type: ignore[no-untyped-def]
    outcome, printed = trained
    for path in (outcome.checkpoint, outcome.metrics_csv, outcome.trajectory, outcome.results):
        assert path.exists(), path
        assert str(path) in printed
    assert outcome.learning_curve is not None and outcome.learning_curve.is_file()
    assert (outcome.checkpoint / "learner.safetensors").is_file()
    for header in ("SR %", "CR %", "MTSC", "TTR"):
        assert header in printed
    row = next(line for line in printed.splitlines() if line.startswith("| speis seed"))
    assert row.endswith("| – |")  # inference time: measured by apps/eval.py, not here
    assert not (outcome.run_dir / "app.json").exists()  # one run-metadata file
    config = json.loads((outcome.run_dir / "config.json").read_text())
    meta = config["app"]
    assert meta["env"] == ENV and meta["algo"] == "speis"
    assert meta["preset"] == "safety-gym/authors-code" and "learner" not in meta
    assert config["algo"] == "speis" and config["learner"]["safety"] is True
    assert config["learner"]["subgoal"]["hidden_sizes"] == [16, 16]


def test_resume_continues_the_run(trained) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    rows_before = len(outcome.metrics_csv.read_text().splitlines())
    cmd = train_app.parse(["resume", str(outcome.run_dir), "--total-env-steps", "900"])
    assert cmd == Resume(str(outcome.run_dir), total_env_steps=900)
    resumed = safenav_train.resume(dataclasses.replace(cmd, progress_bar=False), print_fn=_quiet)
    assert resumed.run_dir == outcome.run_dir
    assert int(resumed.checkpoint.name.removeprefix("step_")) >= 900
    assert len(outcome.metrics_csv.read_text().splitlines()) > rows_before


def test_a_run_folder_of_before_the_refactor_resumes_and_evaluates(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """An app.json that repeats the learner config and the trainer options (the format before
    one run-metadata file) still resumes and evaluates; a foreign one is refused clearly."""
    outcome, _ = trained
    run = tmp_path / outcome.run_dir.name
    shutil.copytree(outcome.run_dir, run)
    config = json.loads((run / "config.json").read_text())
    del config["app"]  # an earlier release's config.json: the trainer's part only
    (run / "config.json").write_text(json.dumps(config))
    legacy = {
        "format": "safenav-app-run",
        "env": ENV,
        "algo": "speis",
        "preset": "safety-gym/authors-code",
        "num_envs": 2,
        "learner": {"algo": config["algo"], "config": config["learner"]},
        "trainer_overrides": {"learning_starts": 200},
        "demonstrations": None,
        "command": "uv run apps/train.py --algo speis",
    }
    (run / "app.json").write_text(json.dumps(legacy))
    steps = int(safenav_train.resolve_checkpoint(run)[1].parent.name.removeprefix("step_"))
    resumed = safenav_train.resume(
        Resume(str(run), total_env_steps=steps + 100, progress_bar=False), print_fn=_quiet
    )
    assert int(resumed.checkpoint.name.removeprefix("step_")) >= steps + 100
    report = safenav_train.evaluate_run(
        EvalOptions(path=str(run), max_tasks=1, plots=0, out=str(tmp_path / "eval")),
        print_fn=_quiet,
    )
    assert report.markdown.is_file()
    (run / "app.json").write_text(json.dumps({**legacy, "algo": "ppo"}))
    with pytest.raises(ValueError, match=r"field 'algo' is 'ppo'; valid: speis, speis-nosafety"):
        safenav_train.resume(Resume(str(run)), print_fn=_quiet)
    (run / "app.json").write_text(json.dumps({**legacy, "format": "something-else"}))
    with pytest.raises(ValueError, match="is not a SafeNav run description"):
        safenav_train.resume(Resume(str(run)), print_fn=_quiet)


def test_eval_on_the_run_writes_table_and_plots(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    result = safenav_train.evaluate_run(
        EvalOptions(path=str(outcome.run_dir), max_tasks=2, plots=1, out=str(tmp_path)),
        print_fn=_quiet,
    )
    assert result.markdown.is_file() and "SR %" in result.markdown.read_text()
    assert len(result.plots) == 1 and result.plots[0].is_file()
    assert 0.0 < result.inference_ms < 100.0


def test_stochastic_eval_samples_is_seeded_and_labelled(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    _, stem = safenav_train.resolve_checkpoint(outcome.run_dir)
    learner = safenav_train.load_learner(stem)
    obs = np.zeros((1, learner.dims.obs_dim), np.float32)
    goal = np.ones((1, learner.dims.goal_dim), np.float32)
    mean = safenav_train.TimedPolicy(learner)(obs, goal)
    sampled = safenav_train.TimedPolicy(learner, deterministic=False)(obs, goal)
    assert np.array_equal(mean, safenav_train.TimedPolicy(learner)(obs, goal))
    assert not np.allclose(mean, sampled)

    def seeded_run() -> Any:
        learner = safenav_train.load_learner(stem)
        learner.generator.manual_seed(7)
        env = gym.make(ENV)
        return safenav_train.evaluate_learner(
            learner, env, max_tasks=2, seed=7, deterministic=False
        )[0]

    assert seeded_run() == seeded_run()
    result = safenav_train.evaluate_run(
        EvalOptions(
            path=str(outcome.run_dir), max_tasks=2, plots=1, out=str(tmp_path), stochastic=True
        ),
        print_fn=_quiet,
    )
    text = result.markdown.read_text()
    assert "stochastic policy" in text and ", stochastic)" in text


def test_bad_names_list_the_valid_ones(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _refused(["ppo"], capsys, "ppo")  # tyro: not a subcommand
    _refused(["sac", "--env", "Nope-v0"], capsys, "--env", "'Nope-v0'", "SafeNav/PointGoal-v0")
    _refused(["speis", "--preset", "doggo/x"], capsys, "'doggo/x'", "valid", "safety-gym/paper")
    _refused(["sac", "--preset", "safety-gym/paper"], capsys, "--preset", "speis / speis-nosafety")
    assert list(tmp_path.iterdir()) == []


def test_flags_are_per_algorithm_and_reach_the_config(capsys: pytest.CaptureFixture[str]) -> None:
    """Each subcommand has the flags of its learner's config only; a bad value names the field
    and the value."""
    cmd = train_app.parse(
        [
            "speis", "--env", "SafeNav/PointGoal-v0", "--learner.lambda-rule", "per_epoch",
            "--learner.lambda-lr", "0.1", "--learner.cost-limit", "20", "--learner.lambda-max",
            "1.5", "--learner.cost-aggregation", "max", "--learner.subgoal-value", "lagrangian",
            "--learner.subgoal.components", "3", "--learner.alpha", "0.1",
        ]
    )  # fmt: skip
    c = cmd.learner
    got = (c.lambda_rule, c.lambda_lr, c.cost_limit, c.lambda_max, c.cost_aggregation)
    assert got == ("per_epoch", 0.1, 20.0, 1.5, "max")
    assert (c.subgoal_value, c.subgoal.components, c.alpha) == ("lagrangian", 3, 0.1)
    floor = train_app.parse(["speis-nosafety", "--learner.entropy-target", "-2"])
    assert floor.learner.entropy_target == -2.0 and floor.learner.safety is False
    clipped = train_app.parse(
        ["sac", "--learner.actor-max-grad-norm", "2", "--learner.critic-max-grad-norm", "6"]
    )
    assert (clipped.learner.actor_max_grad_norm, clipped.learner.critic_max_grad_norm) == (2, 6)
    for argv in (
        ["sac", "--learner.cost-limit", "5"],  # no cost critics, no such flag
        ["sac-lag", "--learner.subgoal-value", "lagrangian"],
        ["sac", "--learner.entropy-target", "-2"],
    ):
        with pytest.raises(SystemExit):
            train_app.parse(argv)
        assert argv[1] in capsys.readouterr().err
    for argv, needle in (
        (["speis-nosafety", "--learner.subgoal-value", "lagrangian"], "needs safety=True"),
        (["sac", "--learner.critic-max-grad-norm", "0"], "critic_max_grad_norm"),
        (["speis", "--learner.subgoal.components", "0"], "components must be an int >= 1"),
        (["speis", "--exploration-noise-beta", "-1"], "exploration_noise_beta"),
        (["speis", "--learner.prior-samples", "0"], "prior_samples must be an int >= 1, got 0"),
    ):
        with pytest.raises(SystemExit):
            train_app.parse(argv)
        assert needle in " ".join(capsys.readouterr().err.split()), argv


def test_eval_errors_are_clear(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    evaluate = safenav_train.evaluate_run
    with pytest.raises(ValueError, match="does not exist"):
        evaluate(EvalOptions(path=str(tmp_path / "missing")))
    (tmp_path / "foreign.json").write_text('{"hello": 1}')
    (tmp_path / "foreign.safetensors").write_bytes(b"x")
    with pytest.raises(ValueError, match="not a learner checkpoint"):
        evaluate(EvalOptions(path=str(tmp_path / "foreign.json"), env=ENV))
    with pytest.raises(ValueError, match="mismatch"):
        evaluate(EvalOptions(path=str(outcome.run_dir), env="SafeNav/PointGoal-v0"))
    bare = tmp_path / "bare"
    bare.mkdir()
    _, stem = safenav_train.resolve_checkpoint(outcome.run_dir)  # the latest
    for suffix in (".json", ".safetensors"):
        shutil.copy(stem.with_name(f"learner{suffix}"), bare / f"learner{suffix}")
    with pytest.raises(ValueError, match="pass --env"):
        evaluate(EvalOptions(path=str(bare)))
    with pytest.raises(ValueError, match="env/checkpoint mismatch"):
        evaluate(EvalOptions(path=str(bare), env="SafeNav/PointGoal-v0", max_tasks=1))
    (bare / "learner.safetensors").write_bytes(b"tampered")
    with pytest.raises(ValueError, match="SHA-256"):
        evaluate(EvalOptions(path=str(bare), env=ENV, max_tasks=1))
    with pytest.raises(ValueError, match="--max-tasks must be an integer >= 1, got 0"):
        evaluate(EvalOptions(path=str(outcome.run_dir), max_tasks=0))


def test_train_with_goal_frame_features(tmp_path: Path) -> None:
    outcome = _train(tmp_path, "speis", "--total-env-steps", "400", "--learner.goal-frame", "env")
    config = json.loads((outcome.run_dir / "config.json").read_text())["learner"]
    assert config["goal_frame"] == {
        "xy": [0, 1],
        "heading": [],
        "heading_scale": 1.0,
        "offset_scale": 1.0,
        "relative_heading": False,
        "axis_ratio": [1.0, 1.0],
    }
    _, learner_config, _ = safenav_train.read_run_config(outcome.run_dir)
    assert learner_config.goal_frame is not None and learner_config.goal_frame.xy == (0, 1)


def test_train_with_pink_noise_and_n_step_returns_records_them_and_resumes(tmp_path: Path) -> None:
    flags = ("--total-env-steps", "500", "--exploration-noise-beta", "1", "--learner.n-step", "3")
    outcome = _train(tmp_path, "speis", *flags)
    config = json.loads((outcome.run_dir / "config.json").read_text())
    assert config["trainer"]["exploration_noise_beta"] == 1.0
    assert config["algo"] == "speis" and config["learner"]["n_step"] == 3
    resumed = safenav_train.resume(
        Resume(str(outcome.run_dir), total_env_steps=700, progress_bar=False), print_fn=_quiet
    )
    assert resumed.run_dir == outcome.run_dir
    config = json.loads((outcome.run_dir / "config.json").read_text())
    assert config["trainer"]["exploration_noise_beta"] == 1.0


def test_train_with_scripted_demonstrations_records_and_keeps_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines: list[str] = []
    polamp = ("--env", "SafeNav/PolampLevel1Authors-v2", "--total-env-steps", "400")
    outcome = _train(tmp_path, "speis", *polamp, "--demo-episodes", "6", print_fn=lines.append)
    demos = json.loads((outcome.run_dir / "config.json").read_text())["app"]["demonstrations"]
    assert demos["episodes"] == 6 and demos["speed"] == 1.5 and demos["transitions"] > 6
    assert any(line.startswith("6 scripted demonstrations (") for line in lines), lines
    state = json.loads((outcome.checkpoint / "trainer.json").read_text())
    assert (state["demo_episodes"], state["demo_transitions"]) == (6, demos["transitions"])
    # the oldest stored episodes are the demonstrations: each reached its goal at <= 1.5 m/s
    from goal_her import HerReplayBuffer

    env = gym.make("SafeNav/PolampLevel1Authors-v2").unwrapped
    buffer = HerReplayBuffer.load(
        outcome.checkpoint / "buffer.npz",
        compute_reward=env.compute_reward,  # type: ignore[attr-defined]
        compute_terminated=env.compute_terminated,  # type: ignore[attr-defined]
    )
    stored = list(buffer.episodes())
    assert sum(len(e.action) for e in stored[:6]) == demos["transitions"]
    assert all(e.reward[-1] > e.reward[0] for e in stored[:6])  # success reward at the end
    before = sorted(tmp_path.iterdir())
    base = ["speis", *TINY, *TINY_SPEIS, "--runs-dir", str(tmp_path)]
    _refused([*base, "--demo-episodes", "2"], capsys, "SafeNav/SweepGoal-v0 is not a POLAMP env")
    polamp_base = [*base, *polamp]
    _refused(
        [*polamp_base, "--demo-episodes", "2", "--demo-speed", "0"],
        capsys,
        "--demo-speed must be a finite number > 0.0, got 0.0",
    )
    _refused(
        [*polamp_base, "--demo-episodes", "-1"],
        capsys,
        "--demo-episodes must be an integer >= 0, got -1",
    )
    _refused([*base, "--plot-task", "999"], capsys, "--plot-task must be in [0, ", "got 999")
    assert sorted(tmp_path.iterdir()) == before  # no run folder for a refused run


def test_runs_started_in_the_same_second_get_their_own_folders(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import safe_sac.trainer_config

    class FrozenClock(datetime):
        @classmethod
        def now(cls, tz: Any = None) -> FrozenClock:
            return cls(2026, 12, 14, 22, 56, 7, tzinfo=tz)

    monkeypatch.setattr(safe_sac.trainer_config, "datetime", FrozenClock)
    flags = ("--total-env-steps", "60", "--eval-max-tasks", "1")
    first = _train(tmp_path, "sac", *flags)
    second = _train(tmp_path, "sac", *flags)
    name = "SafeNav-SweepGoal-v0__sac__seed0__20261214-225607"
    assert (first.run_dir.name, second.run_dir.name) == (name, f"{name}-2")
    assert sorted(p.name for p in tmp_path.iterdir()) == [name, f"{name}-2"]
    for outcome in (first, second):
        assert "app" in json.loads((outcome.run_dir / "config.json").read_text())


@pytest.mark.parametrize(
    "env_id",
    [
        "SafeNav/PolampLevel1-v0",
        "SafeNav/PolampLevel1Authors-v1",  # a 36 m x 41 m world: x and y normalized differently
        "SafeNav/PointGoal-v0",
    ],
)
def test_goal_frame_spec_matches_the_envs_own_helpers(env_id: str) -> None:
    """The torch features the app wires (safe-sac) equal the env's numpy goal-in-robot-frame."""
    import gymnasium as gym
    import numpy as np
    import torch

    from safe_sac import GoalFrameFeatures

    spec = safenav_train.goal_frame_spec(env_id)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=3)
    env.action_space.seed(3)
    states, goals = [], []
    for _ in range(40):
        obs, *_ = env.step(env.action_space.sample())
        states.append(obs["observation"])
        goals.append(obs["desired_goal"])
    s, g = np.array(states), np.array(goals)
    x = torch.as_tensor(np.concatenate([s, g], axis=1), dtype=torch.float64)
    feats = GoalFrameFeatures(spec, s.shape[1])(x)[:, 2 * s.shape[1] :].numpy()
    inner = env.unwrapped
    if env_id.startswith("SafeNav/Polamp"):
        ref = inner.sim.goal_in_car_frame(s, g)  # (dx, dy) in m and dθ
        np.testing.assert_allclose(feats[:, :2] * 10.0, ref[:, :2], atol=1e-4)
        np.testing.assert_allclose(np.arctan2(feats[:, -1], feats[:, -2]), ref[:, 2], atol=1e-5)
    else:
        from safenav_envs.safety_gym.scene import goal_in_robot_frame

        np.testing.assert_allclose(feats[:, :2], goal_in_robot_frame(s, g, inner.layout), atol=1e-5)
    env.close()


def test_polamp_solvability_benchmark_drives_both_datasets(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """The paper's levels print one line per level as before; ``--dataset authors`` drives
    SafeNav/PolampLevel1Authors-v1 at each ``--speeds`` target, on both splits, and draws it;
    ``--kinematics authors`` drives v2."""
    module = importlib.import_module("bench_polamp_solvability")
    script = "bench_polamp_solvability"
    monkeypatch.setattr(sys, "argv", [script, "--max-tasks", "1"])
    module.main()
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("goal tolerance 1.0 m, heading tolerance None, max steer 28°")
    assert [line.split(":")[0] for line in out[1:]] == ["level 1", "level 2"]
    assert all(line.endswith("on 1 validation tasks") for line in out[1:])

    argv = [script, "--dataset", "authors", "--speeds", "2.78", "1.0", "--max-tasks", "2"]
    monkeypatch.setattr(sys, "argv", [*argv, "--train-every", "100", "--figures", str(tmp_path)])
    module.main()
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("SafeNav/PolampLevel1Authors-v1: goal tolerance 1.5 m")
    rows = [line for line in out if line.startswith("level 1")]
    speeds = ["level 1, target speed 2.78 m/s", "level 1, target speed 1.00 m/s"]
    assert [row.split(":")[0] for row in rows] == speeds * 2
    assert [row.split("  on ")[1] for row in rows] == ["2 validation tasks"] * 2 + [
        "2 train tasks"
    ] * 2
    assert all("limit 250)" in row for row in rows)
    assert (tmp_path / "polamp_level1_authors.png").is_file()
    # --task-stats: distances over the whole split (not only the driven tasks), inside 3-12 m
    monkeypatch.setattr(
        sys, "argv", [script, "--dataset", "authors", "--max-tasks", "1", "--task-stats"]
    )
    module.main()
    stats = [line for line in capsys.readouterr().out.splitlines() if "distance" in line]
    assert len(stats) == 1 and stats[0].endswith("over all 50 validation tasks"), stats
    low, high = (float(stats[0].split(k)[1].split(",")[0].rstrip(")")) for k in ("min ", "max "))
    assert 3.0 <= low <= high <= 12.0
    monkeypatch.setattr(sys, "argv", [script, "--dataset", "authors", "--agile"])
    with pytest.raises(SystemExit):
        module.main()
    # --kinematics authors drives v2 (the driver's steering law: test_polamp_driver.py)
    monkeypatch.setattr(sys, "argv", [*argv[:-1], "1", "--kinematics", "authors"])
    module.main()
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("SafeNav/PolampLevel1Authors-v2: goal tolerance 1.5 m")
    assert len([line for line in out if line.startswith("level 1")]) == 2
    monkeypatch.setattr(sys, "argv", [script, "--kinematics", "authors"])
    with pytest.raises(SystemExit):
        module.main()


def test_exploration_noise_kinds() -> None:
    """Every kind has U(−1, 1)'s range; held repeats its draw; pink, red and held are correlated
    from step to step (red the most), white is not; a short run prints one line per kind."""
    module = importlib.import_module("polamp_exploration")
    rng = np.random.default_rng(0)
    for kind, make in module.KINDS.items():
        a = make(rng, 250, 10)
        assert a.shape == (250, 2) and np.all(np.abs(a) <= 1.0), kind
    held = module.held(rng, 25, 10)
    assert np.all(held[:10] == held[0]) and not np.all(held[10] == held[0])

    def lag1(a: np.ndarray) -> float:
        return float(np.corrcoef(a[:-1, 0], a[1:, 0])[0, 1])

    long = 4000
    assert abs(lag1(module.white(rng, long, 1))) < 0.1
    pink, red = module.KINDS["pink"], module.KINDS["red"]
    assert lag1(pink(rng, long, 1)) > 0.5 and lag1(module.held(rng, long, 10)) > 0.5
    assert lag1(red(rng, long, 1)) > lag1(pink(rng, long, 1))
    assert pink(rng, long, 1).std() == pytest.approx(module.UNIFORM_STD, rel=0.15)
    env = module.gym.make("SafeNav/PolampLevel1Authors-v2")
    stats = module.explore(env, "held", 2, 10, 0)
    assert 0.0 <= stats["turn_share"] <= 1.0 and 1.0 <= stats["mean_length"] <= 250.0
    assert "turned > 45° in" in module.describe("held", stats)


def test_polamp_task_stats() -> None:
    """The route pool of the authors' level 1 starts turns in the crossing; the train split never."""
    from safenav_envs.polamp.dataset import PolampTask, level_spec

    module = importlib.import_module("plot_polamp_tasks")
    spec = level_spec(1, "authors")
    turn = next(i for i, p in enumerate(spec.patterns) if p.turns == 1)
    crossing = spec.patterns[turn].waypoints[1]
    tasks = [
        PolampTask(start=(crossing[0] - 6, crossing[1], 0.0), goal=(10, 10, 1.6), pattern=turn),
        PolampTask(start=(crossing[0] - 1, crossing[1], 0.0), goal=(10, 12, 1.6), pattern=turn),
        PolampTask(start=(0.0, 0.0, 0.0), goal=(4.0, 0.0, 0.2), pattern=0),
    ]
    stats = module.task_stats(tasks, spec)
    assert stats["tasks"] == 3 and stats["turn_share"] == pytest.approx(2 / 3)
    assert stats["turns_starting_in_crossing"] == pytest.approx(0.5)
    assert stats["distance_q1"] <= stats["distance_median"] <= stats["distance_q3"]
    assert "67% turns" in module.describe("x", stats)


def test_evidence_matrix_labels_and_refuses_overwriting_copies(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Width, warm-up length and hold are part of a run's label; two runs that would share an
    eval.csv copy are an error that names both folders."""
    module = importlib.import_module("evidence_matrix")
    rows = "global_step,eval/success_rate,eval/collision_rate\n10000,0.2,0.0\n"

    def fake_run(name: str, hidden: list[int], overrides: dict[str, object]) -> Path:
        folder = tmp_path / "runs" / f"SafeNav-PolampLevel1Authors-v2__sac__seed0__{name}"
        folder.mkdir(parents=True)
        meta = {
            "algo": "sac",
            "env": "SafeNav/PolampLevel1Authors-v2",
            "learner": {"config": {"hidden_sizes": hidden, "n_step": 3 if name == "a" else 1}},
            "trainer_overrides": overrides,
            "command": "x",
        }
        (folder / "app.json").write_text(json.dumps(meta))
        (folder / "eval.csv").write_text(rows)
        return folder

    a = fake_run(
        "a",
        [256, 256],
        {
            "learning_starts": 20000,
            "warmup_action_hold": 10,
            "updates_per_step": 1.0,
            "exploration_noise_beta": 1.0,
        },
    )
    assert module.load_run(a).label == "sac+n3+w256x256+ls20000+hold10+utd1+beta1"
    b = fake_run("b", [128, 128], {})
    c = fake_run("c", [128, 128], {})
    assert module.load_run(b).label == "sac"
    # a run folder of the two-file format: the configs are in config.json only
    new = fake_run("new", [128, 128], {})
    meta = json.loads((new / "app.json").read_text())
    learner, trainer = meta.pop("learner")["config"], {"learning_starts": 20000}
    del meta["trainer_overrides"]
    (new / "app.json").write_text(json.dumps(meta))
    (new / "config.json").write_text(json.dumps({"learner": learner, "trainer": trainer}))
    assert module.load_run(new).label == "sac+ls20000"
    # today's format: one config.json with the app's record under "app"
    (new / "app.json").unlink()
    doc = {"learner": learner, "trainer": {"learning_starts": 1000}, "app": meta}
    (new / "config.json").write_text(json.dumps(doc))
    assert module.load_run(new).label == "sac+ls1000"
    out = tmp_path / "out"
    monkeypatch.setattr(sys, "argv", ["evidence_matrix", str(b), str(c), "--out", str(out)])
    with pytest.raises(SystemExit, match="have the same env, label and seed"):
        module.main()
