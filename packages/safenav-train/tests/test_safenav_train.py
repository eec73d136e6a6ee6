"""safenav_train without training: the registry, the presets, the run metadata and the option
checks."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safe_sac import SACConfig, SACLagConfig
from safe_sac.cpo_config import CPOConfig
from safenav_train import (
    ALGOS,
    DEFAULT_ENV,
    RunMeta,
    algo_of,
    learner_defaults,
    preset_name,
    read_run_meta,
    resolve_checkpoint,
    train_defaults,
)
from safenav_train.checks import check_int, check_number
from safenav_train.envs import check_reward
from safenav_train.presets import (
    CPU_SCALE,
    ON_POLICY_NUM_ENVS,
    ON_POLICY_TRAINER,
    RECIPES,
    TRAINER,
)
from safenav_train.runmeta import FORMAT
from safenav_train.session import check_train
from speis import PRESETS, SPEISConfig


@pytest.mark.parametrize("algo", list(ALGOS))
def test_each_algorithm_builds_its_own_config_class(algo: str) -> None:
    config = learner_defaults(algo, DEFAULT_ENV, None)
    assert type(config) is ALGOS[algo].config_class and algo_of(config) == algo
    if ALGOS[algo].on_policy:  # CPO keeps its own (OmniSafe's) defaults: 64×64, no batch
        assert config == CPOConfig()
        return
    for name, value in CPU_SCALE.items():  # the CPU scale is visible as the config's value
        assert getattr(config, name) == value


def test_cpo_trains_on_policy_with_the_dense_goal_reward() -> None:
    goal = train_defaults("cpo", "SafeNav/PointGoal-v0")
    assert ALGOS["cpo"].on_policy and not ALGOS["sac"].on_policy
    assert goal.run.reward == "dense" and goal.run.num_envs == ON_POLICY_NUM_ENVS
    assert goal.trainer == dataclasses.replace(ON_POLICY_TRAINER, env_name="SafeNav-PointGoal-v0")
    assert goal.trainer.learning_starts == 0
    assert train_defaults("cpo", "SafeNav/PolampLevel1-v0").run.reward is None  # no dense reward
    assert train_defaults("sac", "SafeNav/PointGoal-v0").run.reward is None  # default: sparse
    assert check_reward("SafeNav/PointGoal-v0", "dense") == "dense"
    with pytest.raises(ValueError, match="--reward 'dense': only the MuJoCo Goal tasks"):
        check_reward("SafeNav/PolampLevel1-v0", "dense")
    with pytest.raises(ValueError, match="--reward 'shaped' is not one of sparse, dense"):
        check_reward("SafeNav/PointGoal-v0", "shaped")
    with pytest.raises(ValueError, match="--demo-episodes 3: demonstrations go into a replay"):
        check_train(dataclasses.replace(goal, run=dataclasses.replace(goal.run, demo_episodes=3)))


def test_the_speis_presets_keep_their_values_but_the_cpu_scale() -> None:
    config = learner_defaults("speis", "SafeNav/PolampLevel1-v0", "polamp/paper")
    assert isinstance(config, SPEISConfig)
    paper = PRESETS["polamp/paper"].config
    assert config == dataclasses.replace(
        paper,
        subgoal=dataclasses.replace(paper.subgoal, hidden_sizes=(64, 64)),
        limit_horizon=config.limit_horizon,
        **CPU_SCALE,
    )
    assert preset_name("speis", "SafeNav/PointGoal-v0", None) == "safety-gym/authors-code"
    assert preset_name("speis-nosafety", "SafeNav/PolampLevel2-v0", None) == "polamp/authors-code"
    assert preset_name("sac", DEFAULT_ENV, None) is None
    sac_lag = learner_defaults("sac-lag", DEFAULT_ENV, None)
    assert isinstance(sac_lag, SACLagConfig) and not isinstance(
        learner_defaults("sac", DEFAULT_ENV, None), SACLagConfig
    )
    assert isinstance(learner_defaults("sac", DEFAULT_ENV, None), SACConfig)


def test_bad_presets_and_envs_name_the_flag_and_the_value() -> None:
    with pytest.raises(ValueError, match=r"--preset 'safety-gym/paper' is for speis"):
        preset_name("sac-lag", DEFAULT_ENV, "safety-gym/paper")
    with pytest.raises(ValueError, match=r"unknown --preset 'nope'; valid: point-goal/lagrangian"):
        preset_name("speis", DEFAULT_ENV, "nope")
    with pytest.raises(
        ValueError, match=r"unknown env 'Nope-v0' \(--env\); valid: .*SafeNav/SweepGoal-v0"
    ):
        train_defaults("sac", "Nope-v0")
    with pytest.raises(
        ValueError, match="unknown algo 'ppo'; valid: speis, speis-nosafety, sac, sac-lag"
    ):
        train_defaults("ppo", DEFAULT_ENV)


def test_the_trainer_defaults_differ_from_trainer_config_only_where_the_preset_says() -> None:
    default = train_defaults("speis", DEFAULT_ENV)
    assert default.trainer == dataclasses.replace(TRAINER, env_name="SafeNav-SweepGoal-v0")
    assert (TRAINER.total_env_steps, TRAINER.learning_starts, TRAINER.updates_per_step) == (
        70_000,
        5_000,
        0.5,
    )
    for name, recipe in RECIPES.items():
        assert recipe.algo in ALGOS and recipe.source.startswith("docs/RESULTS.md"), name


def write_run_meta(run_dir: Path, meta: RunMeta) -> None:
    """A run folder's ``config.json`` with only the app's record (as the trainer writes it)."""
    (run_dir / "config.json").write_text(
        json.dumps({"app": {"format": FORMAT, **dataclasses.asdict(meta)}})
    )


def test_run_meta_round_trips_and_old_run_folders_read(tmp_path: Path) -> None:
    meta = RunMeta(DEFAULT_ENV, "sac", None, 4, None, "uv run apps/train.py sac")
    write_run_meta(tmp_path, meta)
    assert read_run_meta(tmp_path) == meta
    (tmp_path / "config.json").unlink()  # an earlier release's run folder: app.json
    legacy = {
        "format": "safenav-app-run",
        "env": DEFAULT_ENV,
        "algo": "speis",
        "preset": "safety-gym/authors-code",
        "num_envs": 4,
        "learner": {"algo": "speis", "config": {}},
        "trainer_overrides": {},
        "demonstrations": None,
        "command": "uv run apps/train.py",
    }
    (tmp_path / "app.json").write_text(json.dumps(legacy))
    assert read_run_meta(tmp_path) == RunMeta(
        DEFAULT_ENV, "speis", "safety-gym/authors-code", 4, None, "uv run apps/train.py"
    )
    for field, value, needle in (
        ("env", "this:X", "field 'env' is 'this:X', not a registered SafeNav env id"),
        ("algo", "ppo", "field 'algo' is 'ppo'; valid: speis"),
        ("num_envs", 0, "num_envs"),
        ("preset", 3, "field 'preset' is 3"),
    ):
        (tmp_path / "app.json").write_text(json.dumps({**legacy, field: value}))
        with pytest.raises(ValueError, match=needle):
            read_run_meta(tmp_path)
    with pytest.raises(ValueError, match="is not a SafeNav run folder"):
        read_run_meta(tmp_path / "missing")


def test_checkpoint_paths_that_are_no_checkpoint_are_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        resolve_checkpoint(tmp_path / "missing")
    with pytest.raises(ValueError, match="is not a run folder or a learner checkpoint"):
        resolve_checkpoint(tmp_path)
    write_run_meta(tmp_path, RunMeta(DEFAULT_ENV, "sac", None, 1))
    with pytest.raises(ValueError, match="has no checkpoint yet"):
        resolve_checkpoint(tmp_path)


@given(st.integers(-5, 5), st.integers(0, 3))
def test_check_int_accepts_exactly_the_range_and_names_the_flag(value: int, minimum: int) -> None:
    if value >= minimum:
        assert check_int("--x", value, minimum=minimum) == value
    else:
        with pytest.raises(ValueError, match=rf"--x must be an integer >= {minimum}, got {value}"):
            check_int("--x", value, minimum=minimum)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1.0, True, "1"])
def test_check_number_refuses_what_is_no_finite_number_in_range(value: object) -> None:
    with pytest.raises(ValueError, match="--y must be a finite number >= 0.0, got"):
        check_number("--y", value, minimum=0.0)


def test_a_variant_sets_the_env_dependent_defaults_and_bad_ones_are_named() -> None:
    paper = train_defaults("sac-lag", "SafeNav/PolampLevel1-v0")
    authors = train_defaults("sac-lag", "SafeNav/PolampLevel1-v0", variant="authors-kinematics")
    assert authors.run.variant == "authors-kinematics" and paper.run.variant is None
    # the per-step cost limit's horizon follows the variant's episode limit (300 -> 250)
    assert (paper.learner.limit_horizon, authors.learner.limit_horizon) == (300, 250)
    with pytest.raises(ValueError, match=r"--variant 'authors' is not a variant of "):
        train_defaults("sac", "SafeNav/PolampLevel2-v0", variant="authors")
    with pytest.raises(ValueError, match="valid: paper$"):
        train_defaults("sac", "SafeNav/PointGoal-v0", variant="agile")


def test_run_meta_keeps_the_variant_and_refuses_an_unknown_one(tmp_path: Path) -> None:
    meta = RunMeta("SafeNav/PolampLevel1-v0", "sac", None, 2, variant="agile")
    write_run_meta(tmp_path, meta)
    assert read_run_meta(tmp_path) == meta
    doc = json.loads((tmp_path / "config.json").read_text())
    doc["app"]["variant"] = "rocket"
    (tmp_path / "config.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"field 'variant': --variant 'rocket' is not a variant"):
        read_run_meta(tmp_path)


def _progress_and_eval(run: Path) -> None:
    """A run folder's logs: three progress rows (1, 4 and 30 episodes), two evaluations."""
    rows = [(1000, 1.0, 1), (2000, 0.25, 4), (3000, 0.5, 30)]
    lines = ["global_step,charts/success_rate,charts/window_episodes"]
    lines += [f"{s},{sr},{n}" for s, sr, n in rows]
    (run / "progress.csv").write_text("\n".join(lines) + "\n")
    evals = "global_step,eval/success_rate,eval/collision_rate,eval/mean_cost\n"
    (run / "eval.csv").write_text(evals + "1500,0.1,0.2,9.0\n3000,0.4,0.1,2.5\n")


def test_the_learning_curve_draws_the_budget_and_no_train_sr_of_few_episodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.axes import Axes

    from safenav_train import report

    _progress_and_eval(tmp_path)
    lines: dict[str, tuple[list[float], list[float]]] = {}
    budgets: list[float] = []
    plot, axhline = Axes.plot, Axes.axhline

    def record(ax: Axes, *args: object, **kw: object) -> object:
        lines[str(kw.get("label"))] = (list(args[0]), list(args[1]))  # type: ignore[call-overload]
        return plot(ax, *args, **kw)  # type: ignore[arg-type]

    def record_budget(ax: Axes, y: float, **kw: object) -> object:
        budgets.append(y)
        return axhline(ax, y, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(Axes, "plot", record)
    monkeypatch.setattr(Axes, "axhline", record_budget)
    path = report.plot_learning_curve(tmp_path, tmp_path / "c.png", "t", cost_limit=3.0)
    assert path is not None and path.stat().st_size > 1000
    assert budgets == [3.0]
    train = next(v for k, v in lines.items() if k.startswith("train SR"))
    # the rows of 1 and 4 episodes are not drawn; the row of 30 is
    assert np.isnan(train[1][0]) and np.isnan(train[1][1]) and train[1][2] == 0.5
    report.plot_learning_curve(tmp_path, tmp_path / "d.png", "t")  # no budget: no line
    assert budgets == [3.0]


def test_the_metrics_table_puts_the_budget_next_to_the_mean_cost() -> None:
    from safe_sac.evaluation import EvalResult
    from safenav_train import report

    result = EvalResult(0.9, 0.05, 1.5, 40.0, -3.0, 2.75, 50.0, 100)
    with_d = report.metrics_table([("a", result, None)], 3.0).splitlines()
    assert "| mean cost | budget d |" in with_d[0]
    assert "| 2.75 | 3 | 100 | – |" in with_d[2]
    assert "| 2.75 | – | 100 | 0.500 |" in report.metrics_table([("b", result, 0.5)])
    # no successful episode: MTSC and TTR are "–", not nan
    none = EvalResult(0.0, 0.0, math.nan, math.nan, -3.0, 0.0, 50.0, 100)
    row = report.metrics_table([("c", none, None)]).splitlines()[2]
    assert "nan" not in row and "| 0.0 | 0.0 | – | – | 0.00 |" in row


@given(rows=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 15)), min_size=1, max_size=30))
def test_the_pooled_train_rate_is_the_rate_of_the_latest_ten_or_more_episodes(
    rows: list[tuple[float, int]],
) -> None:
    from safenav_train.report import MIN_WINDOW_EPISODES, pooled_rate

    rates = np.array([r if n else np.nan for r, n in rows])
    counts = np.array([float(n) for _, n in rows])
    got = pooled_rate(rates, counts)
    for i in range(len(rows)):
        n = s = 0.0
        for j in range(i, -1, -1):  # brute force: walk back until enough episodes
            n += counts[j]
            s += (0.0 if np.isnan(rates[j]) else rates[j]) * counts[j]
            if n >= MIN_WINDOW_EPISODES:
                break
        if n >= MIN_WINDOW_EPISODES:
            assert got[i] == pytest.approx(s / n, abs=1e-9)
        else:
            assert np.isnan(got[i])


@pytest.mark.parametrize(
    ("algo", "has_budget"),
    [
        ("sac", False),
        ("sac-lag", True),
        ("speis", True),
        ("speis-nosafety", False),
        ("sac-ncmp", False),
        ("cpo", True),
    ],
)
def test_the_cost_budget_is_the_learners_own(algo: str, has_budget: bool) -> None:
    """The final table's budget d: a constrained learner's ``cost_limit``, none otherwise."""
    from safe_sac.learner import EnvDims
    from safenav_train import ALGOS
    from safenav_train.report import cost_budget

    spec = ALGOS[algo]
    fields = {f.name for f in dataclasses.fields(spec.config_class)}
    extra: dict[str, object] = {"cost_limit": 7.5} if "cost_limit" in fields else {}
    if "safety" in fields:
        extra["safety"] = algo == "speis"
    config = spec.config_class(hidden_sizes=(8,), **extra)  # type: ignore[arg-type]
    learner = spec.learner(EnvDims(4, 4, 2), config, seed=0)  # type: ignore[arg-type]
    assert cost_budget(learner) == (7.5 if has_budget else None)
