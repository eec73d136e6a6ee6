"""Benchmark grids and tables without training: hand-made run folders with known values, the
bootstrap interval on known cases, determinism, and the refusals."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from safe_sac.trainer import TrainerConfig
from safenav_train import ALGOS
from safenav_train.bootstrap import bootstrap_ci
from safenav_train.grids import (
    GRIDS,
    LEVEL1,
    LEVEL2,
    LYAPUNOV_CONTROLLERS,
    SWEEP,
    Budget,
    Claim,
    Grid,
    Setting,
    at_budget,
    check_grid,
    get_grid,
    narrow,
    planner_names,
)
from safenav_train.runmeta import FORMAT
from safenav_train.tables import cell_curves, collect, paired, summary, write_tables
from safenav_train.trials import train_command, trial_dir, trial_state

BUDGET = Budget(total_env_steps=2_000, eval_interval=1_000, checkpoint_interval=1_000)
GRID = Grid(
    "hand-made",
    "Three seeds of SAC-Lag on SweepGoal with known values.",
    methods=("sac-lag",),
    envs=(SWEEP,),
    seeds=(0, 1, 2),
    budget=BUDGET,
    paper_table="safety-gym",
)
FINAL_SR = {0: 0.6, 1: 0.7, 2: 0.8}
FINAL_CR = {0: 0.1, 1: 0.1, 2: 0.4}
FINAL_COST = {0: 2.0, 1: 4.0, 2: 9.0}


def make_run(
    folder: Path, seed: int, env_steps: int = 2_000, algo: str = "sac-lag", cr_plus: float = 0.0
) -> None:
    """A finished run folder as apps/train.py leaves it, with hand-picked evaluations (the
    final CR raised by ``cr_plus``)."""
    folder.mkdir(parents=True)
    trainer = TrainerConfig(total_env_steps=BUDGET.total_env_steps, seed=seed)
    doc = {
        "trainer": trainer.to_json(),
        "algo": algo.replace("-", "_"),
        "learner": ALGOS[algo].config_class().to_json(),
        "dims": {},
        "app": {"format": FORMAT, "env": SWEEP, "algo": algo, "preset": None, "num_envs": 2},
    }
    (folder / "config.json").write_text(json.dumps(doc))
    (folder / "checkpoints").mkdir()
    latest = {"checkpoint": f"step_{env_steps:010d}", "env_steps": env_steps}
    (folder / "checkpoints" / "latest.json").write_text(json.dumps(latest))
    (folder / "results.md").write_text("# done\n")
    head = "global_step,updates,eval/success_rate,eval/collision_rate,eval/mtsc,eval/ttr"
    head += ",eval/mean_cost\n"
    late = seed % 2  # seeds evaluate a vector step or two apart, as real runs do
    rows = [
        f"{1000 + late},10,0.2,0.5,{seed + 1},50,30\n",
        f"{2000 + 2 * late},20,{FINAL_SR[seed]},{FINAL_CR[seed] + cr_plus},3,40,{FINAL_COST[seed]}\n",
    ]
    (folder / "eval.csv").write_text(head + "".join(rows))
    (folder / "progress.csv").write_text(f"global_step,time_s\n1000,5\n2000,{10 * (seed + 1)}\n")


@pytest.fixture
def root(tmp_path: Path) -> Path:
    for cell, seed in GRID.trials():
        make_run(trial_dir(tmp_path, GRID, cell, seed), seed)
    return tmp_path


def test_three_seeds_give_their_range_as_the_95_percent_interval() -> None:
    # each of the 27 resamples of 3 seeds has probability 1/27 > 2.5%: the interval is the range
    est = bootstrap_ci([0.0, 30.0, 90.0], np.random.default_rng(0))
    assert (est.mean, est.low, est.high, est.n) == (40.0, 0.0, 90.0, 3)


def test_the_bootstrap_interval_on_a_known_four_seed_case() -> None:
    # [0, 0, 0, 90]: P(no 90 drawn) = (3/4)^4 = 32% -> low 0; P(>= 3 of 4 draws are 90) =
    # 13/256 = 5.1% > 2.5% and P(4 of 4) = 1/256 < 2.5% -> high = 3 * 90 / 4 = 67.5
    est = bootstrap_ci([0.0, 0.0, 0.0, 90.0], np.random.default_rng(1))
    assert (est.mean, est.low, est.high) == (22.5, 0.0, 67.5)


def test_constant_seeds_and_missing_values() -> None:
    assert bootstrap_ci([5.0, 5.0], np.random.default_rng(0)).low == 5.0
    empty = bootstrap_ci([float("nan")], np.random.default_rng(0))
    assert empty.n == 0 and np.isnan(empty.mean)
    assert bootstrap_ci([1.0, float("nan"), 3.0], np.random.default_rng(0)).n == 2


@given(
    st.lists(st.integers(-1000, 1000), min_size=1, max_size=8),
    st.integers(-500, 500),
    st.integers(0, 2**32 - 1),
)
def test_the_interval_holds_the_mean_and_moves_with_a_shift(
    values: list[int], shift: int, seed: int
) -> None:
    est = bootstrap_ci([float(v) for v in values], np.random.default_rng(seed), resamples=500)
    assert min(values) <= est.low <= est.mean + 1e-9 and est.mean - 1e-9 <= est.high <= max(values)
    moved = bootstrap_ci([float(v + shift) for v in values], np.random.default_rng(seed), 500)
    assert moved.low == pytest.approx(est.low + shift) and moved.high == pytest.approx(
        est.high + shift
    )


def test_the_table_of_three_hand_made_seeds(root: Path, tmp_path: Path) -> None:
    rows = summary(collect(root, GRID))
    (row,) = rows
    sr, cr = row["metrics"]["sr"], row["metrics"]["cr"]  # type: ignore[index]
    assert (sr["mean"], sr["low"], sr["high"], sr["n"]) == pytest.approx((70.0, 60.0, 80.0, 3))
    assert (cr["mean"], cr["low"], cr["high"]) == pytest.approx((20.0, 10.0, 40.0))
    assert row["seeds"] == [0, 1, 2] and row["budget"] == 2_000 and row["wall_s_mean"] == 20.0
    assert row["paper"] == {"sr": 47, "cr": 0, "mtsc": 1.25}
    paths = write_tables(root, GRID, tmp_path / "out", "the command")
    md = paths[0].read_text()
    # d = SAC-Lag's cost_limit 3; the mean eval cost of seeds 2, 4, 9 (no paper column)
    assert "| sac-lag | 0,1,2 | 2,000 | 3 | 70.0 [60.0, 80.0] | 47 | 20.0 [10.0, 40.0] | 0 |" in md
    assert "3.00 [3.00, 3.00] | 1.25 | 40.0 [40.0, 40.0] | – | 5.00 [2.00, 9.00] | 20 |" in md
    assert row["cost_limit"] == 3.0
    cost = row["metrics"]["cost"]  # type: ignore[index]
    assert (cost["mean"], cost["low"], cost["high"]) == pytest.approx((5.0, 2.0, 9.0))
    assert (
        "Command: `the command`" in md
        and (tmp_path / "out/curves/SafeNav-SweepGoal-v0.png").is_file()
    )


def test_the_same_folders_give_the_same_bytes(root: Path, tmp_path: Path) -> None:
    a = write_tables(root, GRID, tmp_path / "a", "cmd")
    b = write_tables(root, GRID, tmp_path / "b", "cmd")
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    c = write_tables(root, GRID, tmp_path / "c", "cmd", seed=1)  # another bootstrap seed
    assert [p.name for p in c] == [p.name for p in a]


def test_a_missing_or_unfinished_run_is_named(root: Path) -> None:
    (cell,) = GRID.cells()
    folder = trial_dir(root, GRID, cell, 1)
    (folder / "results.md").unlink()
    assert trial_state(folder, cell, BUDGET) == "checkpointed"
    with pytest.raises(ValueError, match=r"SafeNav-SweepGoal-v0__sac-lag seed 1 \(checkpointed"):
        collect(root, GRID)
    assert [t.seed for t in collect(root, GRID, partial=True)[0].trials] == [0, 2]
    more = dataclasses.replace(GRID, seeds=(0, 1, 2, 7))
    with pytest.raises(ValueError, match=r"seed 7 \(missing"):
        collect(root, more)


def test_a_run_of_another_cell_is_refused(tmp_path: Path) -> None:
    (cell,) = GRID.cells()
    for seed in GRID.seeds:
        make_run(
            trial_dir(tmp_path, GRID, cell, seed), seed, algo="sac" if seed == 2 else "sac-lag"
        )
    with pytest.raises(ValueError, match="holds sac on SafeNav/SweepGoal-v0 seed 2, not the cell"):
        collect(tmp_path, GRID)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"methods": ()}, "grid 'hand-made': field 'methods' must be a non-empty tuple"),
        (
            {"methods": ("sac-lag", "nope")},
            "grid 'hand-made': field 'methods': unknown method 'nope'",
        ),
        (
            {"envs": ("SafeNav/Nope-v0",)},
            "unknown env 'SafeNav/Nope-v0' \\(grid 'hand-made' field 'envs'\\)",
        ),
        ({"seeds": (0, -1)}, "field 'seeds': -1 is not an integer"),
        ({"seeds": (0, 0)}, "field 'seeds' repeats a value"),
        ({"pending": ("cpo",)}, "field 'pending': 'cpo' is not one of the grid's methods"),
        ({"budget": Budget(0, 1, 1)}, "budget field 'total_env_steps' is 0"),
        (
            {"settings": (Setting("s", learner={"sac-lag": {"alpah": 0.1}}),)},
            "setting 's' field 'learner' of 'sac-lag': no such config field 'alpah' in SACLagConfig",
        ),
        ({"settings": (Setting("a"), Setting("a"))}, "field 'settings' needs distinct names"),
    ],
)
def test_a_malformed_grid_is_refused_naming_the_field(
    change: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        check_grid(dataclasses.replace(GRID, **change))  # type: ignore[arg-type]


def test_shipped_grids_and_narrowing() -> None:
    assert set(GRIDS) == {"smoke", "paper-safety-gym", "cost-frontier", "paper-polamp", "ablation"}
    frontier = get_grid("cost-frontier")
    limits = {s.name: s.learner["speis"]["cost_limit"] for s in frontier.settings}
    assert limits == {
        "d1": 1.0,
        "d3": 3.0,
        "d10": 10.0,
        "d1-pid": 1.0,
        "d3-pid": 3.0,
        "d10-pid": 10.0,
    }
    assert all(s.learner["sac-lag"] == s.learner["speis"] for s in frontier.settings)
    smoke = get_grid("smoke")
    assert 2 <= len(smoke.trials()) <= 4
    g = narrow(
        get_grid("paper-safety-gym"), ["algo=speis", "env=SafeNav/PointGoal-v0", "seeds=0,1"]
    )
    assert [(c.cell_id, s) for c, s in g.trials()] == [
        ("SafeNav-PointGoal-v0__speis", 0),
        ("SafeNav-PointGoal-v0__speis", 1),
    ]
    polamp = get_grid("paper-polamp")
    planners = {"rrt-dubins", "lyapunov-rrt"} & set(planner_names())  # installed?
    assert {c.method for c in polamp.cells()} == {"speis", "sac-ncmp", "sac-lag", "sac", *planners}
    assert all(c.env in (LEVEL1, LEVEL2) for c in polamp.cells())
    gym_cells = get_grid("paper-safety-gym").cells()
    lyapunov = {c.env for c in gym_cells if c.method == "lyapunov-rrt"}
    # on the Goal robots with a committed controller (all four), only where planners is there
    assert lyapunov == (set(LYAPUNOV_CONTROLLERS) - {LEVEL1, LEVEL2} if planners else set())
    with pytest.raises(ValueError, match="unknown grid 'nope'; valid: smoke"):
        get_grid("nope")
    for terms, message in [
        (["algo=nope"], "--only algo=nope: not a method of grid 'smoke'"),
        (
            ["env=SafeNav/PointGoal-v0"],
            "--only env=SafeNav/PointGoal-v0: not an env of grid 'smoke'",
        ),
        (["seeds=a"], "--only seeds=a: not integers"),
        (["colour=red"], "--only 'colour=red': expected KEY=VALUE"),
    ]:
        with pytest.raises(ValueError, match=message):
            narrow(smoke, terms)


def test_a_pending_algorithm_joins_by_name_once_registered(monkeypatch: pytest.MonkeyPatch) -> None:
    paper = get_grid("paper-safety-gym")
    assert "cpo" in {c.method for c in paper.cells()}  # registered since the grid was written
    grid = dataclasses.replace(
        paper, methods=(*paper.methods, "new-algo"), pending=(*paper.pending, "new-algo")
    )
    assert "new-algo" in grid.missing_methods()
    assert "new-algo" not in {c.method for c in grid.cells()}
    with pytest.raises(ValueError, match="pending: not registered yet"):
        narrow(grid, ["algo=new-algo"])
    monkeypatch.setitem(ALGOS, "new-algo", ALGOS["sac-lag"])
    assert "new-algo" in {c.method for c in grid.cells()}
    assert len(narrow(grid, ["algo=new-algo"]).trials()) == 4 * 3


def test_a_trial_is_its_preset_then_its_setting_then_the_budget(tmp_path: Path) -> None:
    ablation = get_grid("ablation")
    cells = {c.method: c for c in ablation.cells()}
    sac_lag = train_command(cells["sac-lag"], 2, ablation.budget, tmp_path / "seed2")
    assert (sac_lag.learner.alpha, sac_lag.learner.learn_alpha) == (0.2, False)
    assert (sac_lag.learner.cost_limit, sac_lag.learner.lambda_init) == (3.0, 0.5)  # type: ignore[attr-defined]
    assert sac_lag.trainer.seed == 2 and sac_lag.trainer.total_env_steps == 500_000
    assert sac_lag.trainer.runs_dir == str(tmp_path) and sac_lag.trainer.run_name == "seed2"
    speis = train_command(cells["speis"], 0, ablation.budget, tmp_path / "seed0")
    assert speis.run.preset == "safety-gym/paper" and speis.learner.alpha == 0.5


def test_a_grid_at_a_smaller_budget_trains_that_long_in_its_own_folders(tmp_path: Path) -> None:
    paper = get_grid("paper-safety-gym")
    small = at_budget(paper, 50_000)
    assert small.name == "paper-safety-gym-50k" and small.cells() == paper.cells()
    assert small.budget == dataclasses.replace(paper.budget, total_env_steps=50_000)
    cell = small.cells()[0]
    assert trial_dir(tmp_path, small, cell, 0) != trial_dir(tmp_path, paper, cell, 0)
    cfg = train_command(cell, 0, small.budget, tmp_path / "seed0")
    assert cfg.trainer.total_env_steps == 50_000
    # intervals longer than the new total are capped at it
    tiny = at_budget(paper, 4_000).budget
    assert (tiny.eval_interval, tiny.checkpoint_interval) == (4_000, 4_000)
    assert at_budget(paper, 1_500_000).name == "paper-safety-gym-1.5M"
    assert at_budget(paper, 1_234).name == "paper-safety-gym-1234"
    for bad, match in [(0, "must be >= 1, got 0"), (True, "must be an int >= 1, got True")]:
        with pytest.raises(ValueError, match=f"--total-env-steps {match}"):
            at_budget(paper, bad)


def test_the_curves_pair_evaluations_a_step_apart(root: Path) -> None:
    (rec,) = collect(root, GRID)
    bands = cell_curves(rec, BUDGET.eval_interval)
    steps, mean, low, high = bands["sr"]
    assert steps == [1000, 2000]
    assert mean.tolist() == pytest.approx([20.0, 70.0])
    assert (low[1], high[1]) == pytest.approx((60.0, 80.0))  # three seeds: their range
    assert bands["cr"][1].tolist() == pytest.approx([50.0, 20.0])


def test_a_claim_is_compared_on_paired_seeds(tmp_path: Path) -> None:
    grid = dataclasses.replace(
        GRID, methods=("sac-lag", "sac"), claims=(Claim("sac-lag", "sac", "cr", "the paper"),)
    )
    for cell, seed in grid.trials():
        plus = {0: 0.1, 1: 0.2, 2: 0.3}[seed] if cell.method == "sac" else 0.0
        make_run(trial_dir(tmp_path, grid, cell, seed), seed, algo=cell.method, cr_plus=plus)
    (row,) = paired(grid, collect(tmp_path, grid))
    adv = row["advantage"]  # sac's CR minus sac-lag's: 10, 20, 30 points
    assert (adv["mean"], adv["low"], adv["high"], adv["n"]) == pytest.approx((20.0, 10.0, 30.0, 3))  # type: ignore[index]
    assert row["verdict"] == "holds"
    md = write_tables(tmp_path, grid, tmp_path / "out", "cmd")[0].read_text()
    assert (
        "| SafeNav/SweepGoal-v0 | sac-lag ahead of sac | CR, % | 3 | 20.0 [10.0, 30.0] | holds | the paper |"
        in md
    )
    backwards = dataclasses.replace(grid, claims=(Claim("sac", "sac-lag", "cr"),))
    assert paired(backwards, collect(tmp_path, backwards))[0]["verdict"] == "reversed"
    with pytest.raises(ValueError, match="claim sac > sac-lag: metric 'speed'; valid: sr, cr"):
        check_grid(dataclasses.replace(grid, claims=(Claim("sac", "sac-lag", "speed"),)))
