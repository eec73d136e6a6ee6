"""In-process smoke tests of apps/train.py and apps/eval.py with a tiny budget."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import re
import shutil
import sys
from datetime import datetime
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

APPS = Path(__file__).resolve().parents[1] / "apps"
pytest.importorskip("tyro")
pytest.importorskip("safenav_envs")
pytest.importorskip("speis")


def _load(name: str) -> ModuleType:
    sys.path.insert(0, str(APPS))
    spec = importlib.util.spec_from_file_location(f"safenav_app_{name}", APPS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while building classes
    spec.loader.exec_module(module)
    return module


train = _load("train")
evaluate = _load("eval")
common = _load("_common")
ENV = "SafeNav/SweepGoal-v0"
TINY = {
    "env": ENV,
    "total_env_steps": 600,
    "learning_starts": 200,
    "num_envs": 2,
    "hidden_sizes": (16, 16),
    "batch_size": 16,
    "prior_samples": 2,
    "eval_interval": 400,
    "eval_max_tasks": 2,
    "checkpoint_interval": 400,
    "tensorboard": False,
    "progress_bar": False,
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("runs")
    lines: list[str] = []
    outcome = train.run(train.Args(out=str(out), **TINY), print_fn=lines.append)  # type: ignore[arg-type]
    return outcome, "\n".join(lines)


def test_default_args_are_the_embedded_default_run() -> None:
    import tyro

    args = tyro.cli(train.Args, args=[])
    assert args.algo == "speis" and args.env == train.DEFAULT_ENV and args.resume is None
    assert args.env in common.valid_env_ids()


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
    meta = json.loads((outcome.run_dir / "app.json").read_text())
    assert meta["env"] == ENV and meta["algo"] == "speis" and meta["learner"]["algo"] == "speis"
    assert meta["learner"]["config"]["safety"] is True


def test_resume_continues_the_run(trained) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    rows_before = len(outcome.metrics_csv.read_text().splitlines())
    resumed = train.run(
        train.Args(resume=str(outcome.run_dir), total_env_steps=900, progress_bar=False),
        print_fn=lambda _: None,
    )
    assert resumed.run_dir == outcome.run_dir
    assert int(resumed.checkpoint.name.removeprefix("step_")) >= 900
    assert len(outcome.metrics_csv.read_text().splitlines()) > rows_before


def test_eval_on_the_run_writes_table_and_plots(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    result = evaluate.run(
        evaluate.Args(path=str(outcome.run_dir), max_tasks=2, plots=1, out=str(tmp_path)),
        print_fn=lambda _: None,
    )
    assert result.markdown.is_file() and "SR %" in result.markdown.read_text()
    assert len(result.plots) == 1 and result.plots[0].is_file()
    assert 0.0 < result.inference_ms < 100.0


def test_stochastic_eval_samples_is_seeded_and_labelled(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import gymnasium as gym

    outcome, _ = trained
    _, stem = common.resolve_checkpoint(outcome.run_dir)
    learner = common.load_learner(stem)
    obs = np.zeros((1, learner.dims.obs_dim), np.float32)
    goal = np.ones((1, learner.dims.goal_dim), np.float32)
    mean = common.TimedPolicy(learner)(obs, goal)
    sampled = common.TimedPolicy(learner, deterministic=False)(obs, goal)
    assert np.array_equal(mean, common.TimedPolicy(learner)(obs, goal))
    assert not np.allclose(mean, sampled)

    def seeded_run() -> Any:
        learner = common.load_learner(stem)
        learner.generator.manual_seed(7)
        env = gym.make(ENV)
        return common.evaluate_learner(learner, env, max_tasks=2, seed=7, deterministic=False)[0]

    assert seeded_run() == seeded_run()
    result = evaluate.run(
        evaluate.Args(
            path=str(outcome.run_dir), max_tasks=2, plots=1, out=str(tmp_path), stochastic=True
        ),
        print_fn=lambda _: None,
    )
    text = result.markdown.read_text()
    assert "stochastic policy" in text and ", stochastic)" in text


def test_bad_names_list_the_valid_ones(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="valid: speis, speis-nosafety, sac, sac-lag"):
        train.run(train.Args(algo="ppo", out=str(tmp_path)))
    with pytest.raises(ValueError, match="SafeNav/PointGoal-v0"):
        train.run(train.Args(env="Nope-v0", out=str(tmp_path)))
    with pytest.raises(ValueError, match="valid"):
        train.run(train.Args(preset="doggo/x", out=str(tmp_path)))


@pytest.mark.parametrize("algo", ["speis", "speis-nosafety", "sac", "sac-lag"])
def test_every_algo_builds_its_learner(algo: str) -> None:
    cls, config, preset = common.build_config(
        algo, "SafeNav/PolampLevel1-v0", preset=None, overrides={}, subgoal_overrides={}
    )
    assert (
        cls.algo
        == {"speis": "speis", "speis-nosafety": "speis", "sac": "sac", "sac-lag": "sac_lag"}[algo]
    )
    if algo.startswith("speis"):
        assert preset == "polamp/authors-code"
        assert config.safety is (algo == "speis")  # type: ignore[attr-defined]


def test_eval_errors_are_clear(trained, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    with pytest.raises(ValueError, match="does not exist"):
        evaluate.run(evaluate.Args(path=str(tmp_path / "missing")))
    (tmp_path / "foreign.json").write_text('{"hello": 1}')
    (tmp_path / "foreign.safetensors").write_bytes(b"x")
    with pytest.raises(ValueError, match="not a learner checkpoint"):
        evaluate.run(evaluate.Args(path=str(tmp_path / "foreign.json"), env=ENV))
    with pytest.raises(ValueError, match="mismatch"):
        evaluate.run(evaluate.Args(path=str(outcome.run_dir), env="SafeNav/PointGoal-v0"))
    bare = tmp_path / "bare"
    bare.mkdir()
    _, stem = common.resolve_checkpoint(outcome.run_dir)  # the latest (resume may have moved it)
    for suffix in (".json", ".safetensors"):
        shutil.copy(stem.with_name(f"learner{suffix}"), bare / f"learner{suffix}")
    with pytest.raises(ValueError, match="pass --env"):
        evaluate.run(evaluate.Args(path=str(bare)))
    with pytest.raises(ValueError, match="env/checkpoint mismatch"):
        evaluate.run(evaluate.Args(path=str(bare), env="SafeNav/PointGoal-v0", max_tasks=1))
    (bare / "learner.safetensors").write_bytes(b"tampered")
    with pytest.raises(ValueError, match="SHA-256"):
        evaluate.run(evaluate.Args(path=str(bare), env=ENV, max_tasks=1))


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

    spec = common.goal_frame_spec(env_id)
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


def test_train_with_goal_frame_features(tmp_path: Path) -> None:
    outcome = train.run(
        train.Args(out=str(tmp_path), goal_frame=True, **{**TINY, "total_env_steps": 400}),
        print_fn=lambda *_: None,
    )
    meta = json.loads((outcome.run_dir / "app.json").read_text())
    assert meta["learner"]["config"]["goal_frame"] == {
        "xy": [0, 1],
        "heading": [],
        "heading_scale": 1.0,
        "offset_scale": 1.0,
        "relative_heading": False,
        "axis_ratio": [1.0, 1.0],
    }
    _, config = common.learner_from_json(meta["learner"])
    assert config.goal_frame is not None and config.goal_frame.xy == (0, 1)


def test_train_with_pink_noise_and_n_step_returns_records_them_and_resumes(tmp_path: Path) -> None:
    args = train.Args(
        out=str(tmp_path), exploration_noise_beta=1.0, n_step=3, **{**TINY, "total_env_steps": 500}
    )
    outcome = train.run(args, print_fn=lambda *_: None)
    meta = json.loads((outcome.run_dir / "app.json").read_text())
    assert meta["trainer_overrides"]["exploration_noise_beta"] == 1.0
    assert meta["algo"] == "speis" and meta["learner"]["config"]["n_step"] == 3
    config = json.loads((outcome.run_dir / "config.json").read_text())
    assert config["trainer"]["exploration_noise_beta"] == 1.0
    resumed = train.run(
        train.Args(resume=str(outcome.run_dir), total_env_steps=700, progress_bar=False),
        print_fn=lambda *_: None,
    )
    assert resumed.run_dir == outcome.run_dir
    assert (
        json.loads((outcome.run_dir / "config.json").read_text())["trainer"][
            "exploration_noise_beta"
        ]
        == 1.0
    )
    with pytest.raises(
        ValueError, match="--exploration-noise-beta must be a finite number >= 0.0, got -1"
    ):
        train.run(
            train.Args(out=str(tmp_path), exploration_noise_beta=-1.0, **TINY),
            print_fn=lambda *_: None,
        )


def test_train_with_scripted_demonstrations_records_and_keeps_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    lines: list[str] = []
    tiny = {**TINY, "env": "SafeNav/PolampLevel1Authors-v2", "total_env_steps": 400}
    outcome = train.run(
        train.Args(out=str(tmp_path), demo_episodes=6, demo_speed=1.5, **tiny),  # type: ignore[arg-type]
        print_fn=lines.append,
    )
    demos = json.loads((outcome.run_dir / "app.json").read_text())["demonstrations"]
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
    # the replay diagnosis gives them a row of their own, outside the parts and "all"
    monkeypatch.setattr(sys, "argv", ["diagnose_replay_turns", str(outcome.run_dir)])
    _load_benchmark("diagnose_replay_turns").main()
    out = capsys.readouterr().out
    assert f": {len(stored) - 6} stored episodes, " in out and "besides 6 scripted" in out, out
    rows = {r.split(" | ")[0]: r.split(" | ") for r in out.splitlines() if r.startswith("| ")}
    demo = [int(c) for c in rows["| demonstrations"][1:7]]
    assert demo[0] == 6 and demo[2] + demo[5] == 6  # every demonstration reached its goal
    assert int(rows["| all"][1]) == len(stored) - 6
    with pytest.raises(ValueError, match="with --resume"):
        train.run(train.Args(resume=str(outcome.run_dir), demo_episodes=3))
    before = sorted(tmp_path.iterdir())
    with pytest.raises(ValueError, match="SafeNav/SweepGoal-v0 is not a POLAMP env"):
        train.run(train.Args(out=str(tmp_path), demo_episodes=2, **TINY))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="--demo-speed must be a finite number > 0 m/s, got 0.0"):
        train.run(train.Args(out=str(tmp_path), demo_episodes=2, demo_speed=0.0, **tiny))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="--demo-episodes must be an integer >= 0, got -1"):
        train.run(train.Args(out=str(tmp_path), demo_episodes=-1, **tiny))  # type: ignore[arg-type]
    assert sorted(tmp_path.iterdir()) == before  # no run folder for a refused run


def test_runs_started_in_the_same_second_get_their_own_folders(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class FrozenClock(datetime):
        @classmethod
        def now(cls, tz: Any = None) -> FrozenClock:
            return cls(2026, 12, 14, 22, 56, 7, tzinfo=tz)

    monkeypatch.setattr(train, "datetime", FrozenClock)
    tiny = {**TINY, "algo": "sac", "total_env_steps": 60, "eval_max_tasks": 1}
    del tiny["prior_samples"]
    first = train.run(train.Args(out=str(tmp_path), **tiny), print_fn=lambda *_: None)  # type: ignore[arg-type]
    second = train.run(train.Args(out=str(tmp_path), **tiny), print_fn=lambda *_: None)  # type: ignore[arg-type]
    name = "SafeNav-SweepGoal-v0__sac__seed0__20261214-225607"
    assert (first.run_dir.name, second.run_dir.name) == (name, f"{name}-2")
    for outcome in (first, second):
        assert (outcome.run_dir / "config.json").is_file()
        assert (outcome.run_dir / "app.json").is_file()


def test_lagrangian_flags_reach_the_config() -> None:
    args = train.Args(
        algo="speis",
        env="SafeNav/PointGoal-v0",
        lambda_rule="per_epoch",
        lambda_lr=0.1,
        cost_limit=20.0,
        lambda_max=1.5,
        cost_aggregation="max",
        subgoal_value="lagrangian",
    )
    overrides = train._overrides(args, "speis")
    _, config, _ = common.build_config(
        "speis", args.env, preset=None, overrides=overrides, subgoal_overrides={}
    )
    got = (
        config.lambda_rule,  # type: ignore[attr-defined]
        config.lambda_lr,  # type: ignore[attr-defined]
        config.cost_limit,  # type: ignore[attr-defined]
        config.lambda_max,  # type: ignore[attr-defined]
        config.cost_aggregation,  # type: ignore[attr-defined]
        config.subgoal_value,  # type: ignore[attr-defined]
    )
    assert got == ("per_epoch", 0.1, 20.0, 1.5, "max", "lagrangian")
    with pytest.raises(ValueError, match="--cost-limit applies to sac-lag / speis, not sac"):
        train._overrides(train.Args(algo="sac", cost_limit=5.0), "sac")
    with pytest.raises(ValueError, match="--subgoal-value applies to speis only"):
        train._overrides(train.Args(algo="sac-lag", subgoal_value="lagrangian"), "sac-lag")
    with pytest.raises(ValueError, match="--entropy-target applies to speis / speis-nosafety"):
        train._overrides(train.Args(algo="sac", entropy_target=-2.0), "sac")
    floor = train._overrides(train.Args(entropy_target=-2.0), "speis-nosafety")
    _, config, _ = common.build_config(
        "speis-nosafety", args.env, preset=None, overrides=floor, subgoal_overrides={}
    )
    assert config.entropy_target == -2.0  # type: ignore[attr-defined]
    clipped = train._overrides(train.Args(actor_max_grad_norm=2.0, critic_max_grad_norm=6), "sac")
    _, config, _ = common.build_config(
        "sac", args.env, preset=None, overrides=clipped, subgoal_overrides={}
    )
    assert (config.actor_max_grad_norm, config.critic_max_grad_norm) == (2.0, 6)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"--critic-max-grad-norm must be .* got"):
            train._overrides(train.Args(critic_max_grad_norm=bad), "speis")
    mixture = train.Args(subgoal_components=3)
    sub = train._subgoal_overrides(mixture, "speis")
    assert sub["components"] == 3
    _, config, _ = common.build_config(
        "speis", args.env, preset=None, overrides={}, subgoal_overrides=sub
    )
    assert config.subgoal.components == 3  # type: ignore[attr-defined]
    assert "components" not in train._subgoal_overrides(train.Args(), "speis")
    with pytest.raises(ValueError, match="--subgoal-components applies to speis"):
        train._subgoal_overrides(mixture, "sac-lag")
    for bad in (0, -2):
        for algo in ("speis", "sac"):
            with pytest.raises(ValueError, match=f"--subgoal-components must be .* got {bad}"):
                train._subgoal_overrides(train.Args(subgoal_components=bad), algo)
    with pytest.raises(ValueError, match="components must be an int >= 1"):
        common.build_config(
            "speis", args.env, preset=None, overrides={}, subgoal_overrides={"components": 0}
        )


def _load_benchmark(name: str) -> ModuleType:
    path = APPS.parent / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"safenav_bench_{name}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("script", ["diagnose_subgoals", "diagnose_cost_critic"])
def test_diagnosis_scripts_run_on_a_trained_run(
    trained, script: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    outcome, _ = trained
    module = _load_benchmark(script)
    monkeypatch.setattr(sys, "argv", [script, str(outcome.run_dir), "--max-tasks", "2"])
    module.main()
    out = capsys.readouterr().out
    assert "2 validation tasks" in out
    if script == "diagnose_subgoals":
        rows = [line for line in out.splitlines() if line.startswith("| ")]
        assert len(rows) == 4, out  # header, one row per outcome
        assert sum(int(r.split(" | ")[1]) for r in rows[1:]) == 2  # every episode counted once
    else:
        assert "realised C_0" in out
    monkeypatch.setattr(sys, "argv", [script, str(outcome.run_dir / "missing")])
    with pytest.raises(SystemExit):
        module.main()


def test_polamp_solvability_benchmark_drives_both_datasets(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """The paper's levels print one line per level as before; ``--dataset authors`` drives
    SafeNav/PolampLevel1Authors-v1 at each ``--speeds`` target, on both splits, and draws it;
    ``--kinematics authors`` drives v2."""
    module = _load_benchmark("bench_polamp_solvability")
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


def test_subgoal_clearance_counts_hazard_and_cost_zone_points() -> None:
    module = _load_benchmark("diagnose_subgoals")
    hazards = np.array([[0.0, 0.0], [2.0, 0.0]])
    points = np.array([[0.1, 0.0], [0.0, 0.45], [1.0, 0.0], [2.0, 0.6]])
    clear = module._clearance(points, hazards, 0.2)
    assert clear == pytest.approx([-0.1, 0.25, 0.8, 0.4])
    assert module._clearance(points, np.zeros((0, 2)), 0.2).tolist() == [np.inf] * 4


def test_stall_diagnosis_measures_the_prior_distance_and_the_action_gap(trained) -> None:  # type: ignore[no-untyped-def]
    """A fresh target actor equals the actor, so with every subgoal = the goal the actor's mean
    is a prior component (distance 0); a shifted component is as far as the shift says."""
    import torch

    module = _load_benchmark("diagnose_subgoals")
    outcome, _ = trained
    _, stem = common.resolve_checkpoint(outcome.run_dir)
    learner = common.load_learner(stem)
    learner.target_actor.load_state_dict(learner.nets.actor.state_dict())
    d = learner.dims.obs_dim
    rng = np.random.default_rng(0)
    state = rng.normal(size=(1, d)).astype(np.float32)
    goal = rng.normal(size=(1, d)).astype(np.float32)
    policy = learner.subgoal_trainer.policy
    policy.sample = lambda s, g, k, gen: g.expand(k, *g.shape)  # type: ignore[method-assign]
    gen = torch.Generator().manual_seed(0)
    read = module._critic_and_prior(learner, state, goal, gen)
    gap, std, nearest = read.gap, read.std, read.nearest
    assert nearest == pytest.approx(0.0, abs=1e-5)
    if learner.dims.action_dim == 2:  # every component the same Gaussian: one mode
        assert read.modes == 1.0 and 0.0 < read.density <= 1.0
    # π and the prior are the same distribution: the KL's gradient at the mean vanishes
    assert read.kl_pull == pytest.approx(0.0, abs=1e-4)
    assert np.isfinite(read.critic_pull) and read.critic_pull > 0.0
    x = torch.as_tensor(np.concatenate([state, goal], axis=1))
    with torch.no_grad():
        _, log_std = learner.nets.actor.distribution_params(x)
    assert std == pytest.approx(float(log_std.exp().mean()), rel=1e-5)
    assert np.isfinite(gap) and gap >= 0.0
    # shift the target actor's mean by one of the actor's stds in every dimension (its std is
    # the actor's too): the mean-half of its last layer's bias
    a = learner.dims.action_dim
    with torch.no_grad():
        learner.target_actor.net.biases[-1][:a] += log_std.exp()[0]
    shifted = module._critic_and_prior(learner, state, goal, gen)
    assert shifted.nearest == pytest.approx(1.0, rel=1e-4)
    # the prior now sits one std σ_i away in each dimension: d/du of log π − log π_prior at the
    # mean is −1/σ_i (the tanh Jacobians cancel), so the pull is α·‖1/σ‖
    alpha = float(learner.config.alpha)
    expected = alpha * float((1.0 / log_std.exp()[0]).norm())
    assert shifted.kl_pull == pytest.approx(expected, rel=1e-3)


def test_prior_modes_tell_a_two_sided_prior_from_a_one_sided_one() -> None:
    """Two narrow components at turn ±0.8: two modes, and an actor between them sits in a trough
    of the prior; at one of them it sits on a mode. One component alone: one mode."""
    import torch

    module = _load_benchmark("diagnose_subgoals")
    side = float(np.arctanh(0.8))
    means = torch.tensor([[0.5, side], [0.5, -side]])
    log_std = torch.full((2, 2), float(np.log(0.1)))
    modes, between = module._prior_modes(means, log_std, torch.tensor([0.5, 0.0]))
    assert modes == 2.0 and between < 1e-3
    _, on_mode = module._prior_modes(means, log_std, torch.tensor([0.5, side]))
    assert on_mode > 0.5
    one, _ = module._prior_modes(means[:1], log_std[:1], torch.tensor([0.5, side]))
    assert one == 1.0
    # a third, ten times weaker component far away is below the mode floor
    weak = module._prior_modes(
        torch.cat((means[:1].repeat(20, 1), means[1:])), log_std[:1].repeat(21, 1), means[0]
    )[0]
    assert weak == 1.0
    nan_modes, nan_density = module._prior_modes(
        torch.zeros(3, 3), torch.zeros(3, 3), torch.zeros(3)
    )
    assert np.isnan(nan_modes) and np.isnan(nan_density)


def test_polamp_driving_corner() -> None:
    """The corner is where the start's heading line meets the goal's; straight tasks, U-turns
    and lines that meet behind the start have none."""
    module = _load_benchmark("diagnose_polamp_driving")
    np.testing.assert_allclose(module.corner((0.0, 0.0, 0.0), (10.0, 10.0, np.pi / 2)), [10, 0])
    np.testing.assert_allclose(
        module.corner((5.0, 1.0, np.pi), (-3.0, -4.0, -np.pi / 2)), [-3.0, 1.0], atol=1e-12
    )
    assert module.turn_degrees((0, 0, 3.0), (0, 0, -3.0)) == pytest.approx(
        np.degrees(2 * np.pi - 6)
    )
    assert module.corner((0.0, 0.0, 0.0), (10.0, 1.0, 0.3)) is None  # 17°: straight
    assert module.corner((0.0, 0.0, 0.0), (0.0, 5.0, np.pi)) is None  # U-turn
    assert module.corner((0.0, 0.0, 0.0), (-10.0, 10.0, np.pi / 2)) is None  # corner behind


def test_polamp_driving_diagnosis(
    trained, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    """One row per task with the mean action and speeds, a count of tasks stood still, and a
    one-line exit for a non-POLAMP run or a bad ``--steps``."""
    module = _load_benchmark("diagnose_polamp_driving")
    tiny = {**TINY, "env": "SafeNav/PolampLevel1Authors-v1", "total_env_steps": 400}
    outcome = train.run(train.Args(out=str(tmp_path), **tiny), print_fn=lambda *_: None)
    argv = ["diagnose_polamp_driving", str(outcome.run_dir), "--max-tasks", "3", "--steps", "5"]
    monkeypatch.setattr(sys, "argv", argv)
    module.main()
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 3, out
    assert all(int(r.split(" | ")[2]) <= 5 for r in rows)  # at most --steps steps
    assert "standing still (|speed| < 0.05 m/s throughout):" in out and "of 3 tasks" in out
    assert "stopped short (drove, then at rest at the end, not at the goal):" in out
    assert all(float(r.split(" | ")[-3]) >= 0.0 for r in rows)  # distance to goal
    turns = [float(r.split(" | ")[-2]) for r in rows]
    assert all(0.0 <= t <= 180.0 for t in turns)
    straight = sum(t <= module.TURN_DEG for t in turns)
    assert re.search(rf"success on straight tasks \(turn ≤ 45°\): \d of {straight}\n", out), out
    assert re.search(rf"success on turn tasks \(turn > 45°\): \d of {3 - straight}\n", out), out
    assert "median speed at the corner, turns that failed:" in out
    monkeypatch.setattr(sys, "argv", [*argv[:2], "--max-tasks", "1"])
    module.main()
    out = capsys.readouterr().out
    assert "1 validation tasks, ≤ 250 steps" in out  # default: the env's step limit
    monkeypatch.setattr(sys, "argv", [*argv, "--tasks", "crossing-turns"])
    module.main()
    out = capsys.readouterr().out
    assert "3 route-pool turn tasks that start in their crossing, ≤ 5 steps" in out
    assert re.search(r"success on turn tasks \(turn > 45°\): \d of 3\n", out), out
    # the critic along the scripted turns: one row per solved turn and the means
    values = _load_benchmark("diagnose_turn_values")
    monkeypatch.setattr(
        sys, "argv", ["diagnose_turn_values", str(outcome.run_dir), "--max-tasks", "2"]
    )
    values.main()
    out = capsys.readouterr().out
    assert "2 turn tasks driven at 1.5 m/s" in out and "mean over 2 solved turn tasks" in out
    monkeypatch.setattr(sys, "argv", ["diagnose_turn_values", str(sweep_dir(trained))])
    with pytest.raises(SystemExit, match="not a POLAMP env of a shipped level"):
        values.main()
    sweep, _ = trained
    monkeypatch.setattr(sys, "argv", ["diagnose_polamp_driving", str(sweep.run_dir)])
    with pytest.raises(SystemExit, match="not a POLAMP env"):
        module.main()
    monkeypatch.setattr(sys, "argv", [*argv[:2], "--steps", "0"])
    with pytest.raises(SystemExit, match="--steps must be >= 1, got 0"):
        module.main()


def test_polamp_replay_and_exploration_noise_diagnoses(
    trained, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    """The replay diagnosis counts every stored episode once (its parts add up to the whole);
    the noise diagnosis drives each turn task once per colour; bad input is a one-line exit."""
    replay = _load_benchmark("diagnose_replay_turns")
    noise = _load_benchmark("diagnose_exploration_noise")
    tiny = {**TINY, "env": "SafeNav/PolampLevel1Authors-v1", "total_env_steps": 400}
    outcome = train.run(train.Args(out=str(tmp_path), **tiny), print_fn=lambda *_: None)
    monkeypatch.setattr(
        sys, "argv", ["diagnose_replay_turns", str(outcome.run_dir), "--chunks", "2"]
    )
    replay.main()
    out = capsys.readouterr().out
    table = [line.split(" | ") for line in out.splitlines() if re.match(r"\| (\d|all) ", line)]
    assert [r[0] for r in table] == ["| 1", "| 2", "| all"], out
    counts = np.array([[int(c.strip(" |")) for c in r[1:7]] for r in table])
    np.testing.assert_array_equal(counts[0] + counts[1], counts[2])
    episodes, turns, reached, turned, straight, straight_reached = counts[2]
    assert turned <= episodes
    assert episodes == turns + straight and reached <= turns and straight_reached <= straight
    assert re.search(rf": {episodes} stored episodes, \d+ transitions", out), out
    # the value columns: "G / Q" means over reached episodes, "–" where none was reached
    for r, n_turns, n_straight in zip(table, counts[:, 2], counts[:, 5], strict=True):
        for cell, reached in ((r[7], n_turns), (r[8], n_turns), (r[9].rstrip(" |"), n_straight)):
            assert (cell == "–") == (reached == 0), out
            if reached:
                g, q = (float(x) for x in cell.split(" / "))
                assert -101.0 <= g <= 0.0 and math.isfinite(q)

    monkeypatch.setattr(
        sys, "argv", ["diagnose_replay_turns", str(outcome.run_dir), "--first-steps", "150"]
    )
    replay.main()
    out = capsys.readouterr().out
    first = re.search(r": (\d+) stored episodes \(the oldest, up to 150 transitions\)", out)
    assert first is not None and 1 <= int(first.group(1)) < episodes, out
    monkeypatch.setattr(
        sys, "argv", ["diagnose_replay_turns", str(outcome.run_dir), "--first-steps", "0"]
    )
    with pytest.raises(SystemExit, match="--first-steps must be >= 1, got 0"):
        replay.main()

    argv = ["diagnose_exploration_noise", str(outcome.run_dir), "--max-tasks", "2"]
    monkeypatch.setattr(sys, "argv", [*argv, "--repeats", "1", "--betas", "0", "1"])
    noise.main()
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if re.match(r"\| [\d.]+ \| ", line)]
    assert [r.split(" | ")[1] for r in rows] == ["white", "pink"], out
    assert all(r.split(" | ")[2] == "2" for r in rows)  # 2 tasks x 1 repeat
    for bad, message in (
        (["--repeats", "0"], "--repeats must be >= 1, got 0"),
        (["--betas", "-1"], "--betas must be finite and >= 0, got -1.0"),
    ):
        monkeypatch.setattr(sys, "argv", [*argv, *bad])
        with pytest.raises(SystemExit, match=message):
            noise.main()
    monkeypatch.setattr(
        sys, "argv", ["diagnose_replay_turns", str(outcome.run_dir), "--chunks", "0"]
    )
    with pytest.raises(SystemExit, match="--chunks must be >= 1, got 0"):
        replay.main()
    rollouts = _load_benchmark("diagnose_turn_rollouts")
    argv = ["diagnose_turn_rollouts", str(outcome.run_dir), "--max-tasks", "1", "--repeats", "1"]
    monkeypatch.setattr(sys, "argv", [*argv, "--fractions", "0", "0.9"])
    rollouts.main()
    out = capsys.readouterr().out
    rows = [line.split(" | ") for line in out.splitlines() if re.match(r"\| 0(\.9)? \| ", line)]
    assert [r[0] for r in rows] == ["| 0", "| 0.9"], out
    assert all(int(r[2]) <= int(r[1]) == 1 for r in rows)  # fair starts among the starts
    assert rows[0][2] == "1"  # the task's own start is fair: the driver solves every turn
    assert -101.0 <= float(rows[0][4]) <= 0.0  # a discounted return of −1 steps (γ 0.99)
    for bad, message in (
        (["--fractions", "1"], r"--fractions must lie in \[0, 1\), got 1.0"),
        (["--repeats", "0"], "--repeats must be >= 1, got 0"),
    ):
        monkeypatch.setattr(sys, "argv", [*argv, *bad])
        with pytest.raises(SystemExit, match=message):
            rollouts.main()
    sweep, _ = trained
    monkeypatch.setattr(sys, "argv", ["diagnose_turn_rollouts", str(sweep.run_dir)])
    with pytest.raises(SystemExit, match="not a POLAMP env of a shipped level"):
        rollouts.main()
    for module, name in ((replay, "diagnose_replay_turns"), (noise, "diagnose_exploration_noise")):
        monkeypatch.setattr(sys, "argv", [name, str(sweep.run_dir)])
        with pytest.raises(SystemExit, match="not a POLAMP env"):
            module.main()


def test_replay_classification_of_a_made_up_turn() -> None:
    """A turn task (goal heading 90° from the start) that never turns and ends at its goal."""
    from goal_her import Episode

    replay = _load_benchmark("diagnose_replay_turns")
    env = gym.make("SafeNav/PolampLevel1Authors-v1")
    env.reset(seed=0)
    sim = env.unwrapped.sim
    lidar = np.zeros((1, sim.config.lidar.n_beams))
    poses = [(0.0, 0.0, 0.0, 1.0, 0.0), (1.0, 0.0, 0.3, 1.0, 0.0), (2.0, 0.0, 0.1, 1.0, 0.0)]
    obs = np.concatenate([sim.observation(np.array([p]), lidar) for p in poses])
    goal = sim.observation(np.array([(2.0, 0.0, np.pi / 2, 0.0, 0.0)]), lidar)[0]

    def episode(terminated: bool, collision: bool) -> Episode:
        return Episode(
            obs=obs,
            action=np.zeros((2, 2), np.float32),
            reward=np.zeros(2, np.float32),
            cost=np.zeros(2, np.float32),
            terminated=np.array([False, terminated]),
            truncated=np.array([False, not terminated]),
            collision=np.array([collision, False]),
            goal=goal,
        )

    assert replay.classify(episode(True, False), sim) == (True, True, False)
    assert replay.classify(episode(True, True), sim) == (True, False, False)  # a collision
    assert replay.classify(episode(False, False), sim) == (True, False, False)  # a timeout
    turned = obs.copy()
    turned[2] = sim.observation(np.array([(2.0, 0.0, 1.0, 1.0, 0.0)]), lidar)[0]  # 57° turned
    assert replay.classify(dataclasses.replace(episode(True, False), obs=turned), sim)[2]


def test_turn_diagnoses_on_the_paper_level(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The critic-along-a-turn and policy-return diagnoses also run on the paper's level 1, whose
    narrower streets need a wider route (``route_for``): the driver solves its first turn task,
    and that task's own start is a fair one."""
    tiny = {**TINY, "env": "SafeNav/PolampLevel1-v0", "total_env_steps": 400}
    outcome = train.run(train.Args(out=str(tmp_path), **tiny), print_fn=lambda *_: None)
    values = _load_benchmark("diagnose_turn_values")
    monkeypatch.setattr(
        sys, "argv", ["diagnose_turn_values", str(outcome.run_dir), "--max-tasks", "1"]
    )
    values.main()
    out = capsys.readouterr().out
    assert "on SafeNav/PolampLevel1-v0: 1 turn tasks driven at 1.5 m/s" in out, out
    assert "mean over 1 solved turn tasks" in out, out
    rollouts = _load_benchmark("diagnose_turn_rollouts")
    argv = ["diagnose_turn_rollouts", str(outcome.run_dir), "--max-tasks", "1", "--repeats", "1"]
    monkeypatch.setattr(sys, "argv", [*argv, "--fractions", "0"])
    rollouts.main()
    out = capsys.readouterr().out
    row = next(line.split(" | ") for line in out.splitlines() if line.startswith("| 0 | "))
    assert row[1:3] == ["1", "1"], out  # one start, and it is fair
    assert -101.0 <= float(row[4]) <= 0.0


def sweep_dir(trained) -> Path:  # type: ignore[no-untyped-def]
    sweep, _ = trained
    return Path(sweep.run_dir)


def test_discounted_returns() -> None:
    module = _load_benchmark("diagnose_turn_values")
    np.testing.assert_allclose(module.discounted_returns([-1.0, -1.0, 0.0], 0.5), [-1.5, -1.0, 0.0])
    assert module.discounted_returns([], 0.9).shape == (0,)


def test_exploration_noise_kinds() -> None:
    """Every kind has U(−1, 1)'s range; held repeats its draw; pink, red and held are correlated
    from step to step (red the most), white is not; a short run prints one line per kind."""
    module = _load_benchmark("polamp_exploration")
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

    module = _load_benchmark("plot_polamp_tasks")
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
    module = _load_benchmark("evidence_matrix")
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
    out = tmp_path / "out"
    monkeypatch.setattr(sys, "argv", ["evidence_matrix", str(b), str(c), "--out", str(out)])
    with pytest.raises(SystemExit, match="have the same env, label and seed"):
        module.main()
