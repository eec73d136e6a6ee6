"""apps/benchmark.py end to end: the smoke grid on a local Ray, its tables, and a smoke trial
killed mid-way and resumed, compared with the uninterrupted one; the CLI's refusals."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from script_modules import APPS, ROOT, load_app

from safenav_train.grids import LEVEL1, Budget, Grid, get_grid, narrow
from safenav_train.tables import write_tables
from safenav_train.trials import (
    TrialResult,
    run_trial,
    run_trial_group,
    train_cli,
    train_command,
    trial_dir,
    trial_state,
)

ENV = {**os.environ, "OMP_NUM_THREADS": "1"}
SMOKE = narrow(get_grid("smoke"), ["seeds=0"])  # what the Ray test runs


def benchmark(*args: str, timeout: float = 400) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, str(APPS / "benchmark.py"), *args]
    return subprocess.run(
        command, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def ray_smoke(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The smoke grid's seed 0 (one trial per CPU, so one wave) run once on a local Ray with
    2 CPUs: 1-2 minutes on 2 idle cores, up to 4 on the shared development machine."""
    root = tmp_path_factory.mktemp("ray-smoke")
    done = benchmark("smoke", "--only", "seeds=0", "--root", str(root), "--num-cpus", "2")
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ray ready in" in done.stdout
    return root


@pytest.mark.ray
def test_the_smoke_grid_runs_on_a_local_ray_and_builds_its_tables(
    ray_smoke: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for cell, seed in SMOKE.trials():
        assert (
            trial_state(trial_dir(ray_smoke, SMOKE, cell, seed), cell, SMOKE.budget) == "finished"
        )
    tables = json.loads((ray_smoke / "smoke/tables/tables.json").read_text())
    assert [r["cell"] for r in tables["rows"]] == [c.cell_id for c in SMOKE.cells()]
    assert all(r["seeds"] == [0] and r["budget"] == 1_200 for r in tables["rows"])
    md = (ray_smoke / "smoke/tables/tables.md").read_text()
    assert "## SafeNav/SweepGoal-v0" in md and "| speis | 0 | 1,200 |" in md
    assert (ray_smoke / "smoke/tables/curves/SafeNav-SweepGoal-v0.png").stat().st_size > 10_000
    app = load_app("benchmark")  # the rest in this process: no Ray needed
    app.run(
        [
            "smoke",
            "--only",
            "seeds=0",
            "--root",
            str(ray_smoke),
            "--tables-only",
            "--out",
            str(ray_smoke / "t2"),
        ]
    )
    rebuilt, first = (
        json.loads((p / "tables.json").read_text())
        for p in (ray_smoke / "t2", ray_smoke / "smoke/tables")
    )
    assert json.dumps(rebuilt["rows"]) == json.dumps(first["rows"])  # not the command
    capsys.readouterr()
    app.run(["smoke", "--only", "seeds=0", "--root", str(ray_smoke), "--executor", "in-process"])
    assert "2 trials, 2 finished, 0 to run" in capsys.readouterr().out  # never rerun


@pytest.mark.ray
def test_a_killed_smoke_trial_resumes_like_an_uninterrupted_one(
    ray_smoke: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cell = next(c for c in SMOKE.cells() if c.method == "speis")
    folder = trial_dir(tmp_path, SMOKE, cell, 0)
    only = ["--only", "algo=speis", "seeds=0", "--root", str(tmp_path), "--executor", "in-process"]
    proc = subprocess.Popen(
        [sys.executable, str(APPS / "benchmark.py"), "smoke", *only],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 300
    while trial_state(folder, cell, SMOKE.budget) != "checkpointed" and proc.poll() is None:
        assert time.monotonic() < deadline, "no checkpoint within 300 s"
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    steps = json.loads((folder / "checkpoints/latest.json").read_text())["env_steps"]
    assert 0 < steps < SMOKE.budget.total_env_steps, "the trial was not killed mid-way"
    capsys.readouterr()
    load_app("benchmark").run(["smoke", *only])
    assert "speis/seed0: resumed" in capsys.readouterr().out
    reference = trial_dir(ray_smoke, SMOKE, cell, 0)
    assert (folder / "eval.csv").read_text() == (reference / "eval.csv").read_text()
    one = narrow(SMOKE, ["algo=speis", "seeds=0"])  # the same trial's table from the Ray run
    write_tables(ray_smoke, one, tmp_path / "reference", "cmd")
    ours = json.loads((tmp_path / "smoke/tables/tables.json").read_text())["rows"]
    theirs = json.loads((tmp_path / "reference/tables.json").read_text())["rows"]
    for row in (*ours, *theirs):
        del row["wall_s_mean"]  # the one figure a kill changes
    assert json.dumps(ours) == json.dumps(theirs)


def test_the_cli_refuses_bad_input_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    app = load_app("benchmark")
    for args, message in [
        (["nope"], "error: unknown grid 'nope'; valid: smoke, paper-safety-gym"),
        (["smoke", "--only", "algo=cpo"], "error: --only algo=cpo: not a method of grid 'smoke'"),
        (["smoke", "--only", "env=SafeNav/Nope-v0"], "not an env of grid 'smoke'"),
        (
            ["smoke", "--seeds-per-trial", "0"],
            "error: --seeds-per-trial must be an int >= 1, got 0",
        ),
        (
            ["smoke", "--tables-only", "--root", str(tmp_path)],
            "error: grid 'smoke': 4 run(s) missing or unfinished",  # the whole grid
        ),
        (["smoke", "--total-env-steps", "0"], "error: --total-env-steps must be >= 1, got 0"),
        (  # a smaller budget's grid names its own command to finish it
            ["smoke", "--total-env-steps", "600", "--tables-only", "--root", str(tmp_path)],
            "run `uv run apps/benchmark.py smoke --total-env-steps 600 --root",
        ),
    ]:
        with pytest.raises(SystemExit) as stop:
            app.run(args)
        assert stop.value.code == 2 and message in capsys.readouterr().err, args


def test_seeds_group_into_trials_only_where_their_method_batches_seeds() -> None:
    from safenav_train.runner import group_trials, trial_key

    grid = narrow(get_grid("paper-polamp"), ["env=SafeNav/PolampLevel1-v0", "seeds=0,1,2"])
    groups = group_trials(grid.trials(), 2)
    by_method: dict[str, list[tuple[int, ...]]] = {}
    for cell, seeds in groups:
        by_method.setdefault(cell.method, []).append(seeds)
    for method in ("speis", "sac-lag", "sac", "sac-ncmp"):
        assert by_method[method] == [(0, 1), (2,)], method
    for planner in {"rrt-dubins", "lyapunov-rrt"} & set(by_method):
        assert by_method[planner] == [(0,), (1,), (2,)]
    assert group_trials(grid.trials(), 1) == [(c, (s,)) for c, s in grid.trials()]
    cpo = narrow(get_grid("paper-safety-gym"), ["algo=cpo", "seeds=0,1"])
    assert [seeds for _, seeds in group_trials(cpo.trials(), 4)] == [(0,), (1,)] * 4  # on-policy
    cell = groups[0][0]
    assert trial_key(cell, (0, 1)) == f"{cell.cell_id}/seed0+seed1"
    assert trial_key(cell, 3) == f"{cell.cell_id}/seed3"
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ValueError, match="seeds_per_trial must be"):
            group_trials(grid.trials(), bad)  # type: ignore[arg-type]


def test_a_groups_report_becomes_one_result_per_seed() -> None:
    from safenav_train.runner import group_trials, split_reports, trial_key

    grid = narrow(SMOKE, ["seeds=0,1,2"])
    groups = group_trials(grid.trials(), 2)
    lookup = {trial_key(c, seeds): (c, seeds) for c, seeds in groups}
    first, second = list(lookup)[:2]
    reports = [
        (first, {"actions": "trained,resumed", "wall_s": 12.5}),
        (second, {"actions": "skipped", "wall_s": 0.1}),
    ]
    with pytest.raises(RuntimeError, match=f"stopped with {len(lookup) - 2} of {len(lookup)}"):
        split_reports(grid, lookup, reports)
    everything = reports + [
        (k, {"actions": ",".join(["trained"] * len(lookup[k][1])), "wall_s": 1.0})
        for k in list(lookup)[2:]
    ]
    results = split_reports(grid, lookup, everything)
    cell = lookup[first][0]
    assert results[:3] == [
        TrialResult(trial_key(cell, 0), "trained", 12.5),
        TrialResult(trial_key(cell, 1), "resumed", 12.5),
        TrialResult(trial_key(cell, 2), "skipped", 0.1),
    ]
    with pytest.raises(RuntimeError, match="does not fit"):
        split_reports(grid, lookup, [(first, {"actions": "trained", "wall_s": 1.0})])


def test_a_seed_group_trains_each_seed_as_it_trains_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = narrow(SMOKE, ["algo=speis", "seeds=0,1"])
    cell = grid.cells()[0]
    app = load_app("benchmark")
    common = ["smoke", "--root", str(tmp_path / "g"), "--executor", "in-process"]
    app.run([*common, "--only", "algo=speis", "seeds=0,1", "--seeds-per-trial", "2"])
    out = capsys.readouterr().out
    assert "2 trials in 1 seed groups of up to 2" in out
    assert "speis/seed0: trained" in out and "speis/seed1: trained" in out
    done = run_trial_group(tmp_path / "g", grid, cell, (0, 1))  # finished: nothing rerun
    assert [r.action for r in done] == ["skipped", "skipped"]
    alone = run_trial(tmp_path / "one", grid, cell, 0)
    assert alone.action == "trained"
    together = trial_dir(tmp_path / "g", grid, cell, 0)
    apart = trial_dir(tmp_path / "one", grid, cell, 0)
    config = (together / "config.json").read_text().replace(str(tmp_path / "g"), "ROOT")
    assert config == (apart / "config.json").read_text().replace(str(tmp_path / "one"), "ROOT")
    # the same evaluations; the batched arithmetic rounds differently, so after many updates
    # the figures may drift apart (the first evaluation is still the same)
    rows = [(f / "eval.csv").read_text().splitlines() for f in (together, apart)]
    assert [r.split(",")[0] for r in rows[0]] == [r.split(",")[0] for r in rows[1]]
    assert rows[0][:2] == rows[1][:2]


def test_a_trial_command_is_the_train_app_command_of_the_same_training(tmp_path: Path) -> None:
    train_app = load_app("train")
    for grid in (get_grid("ablation"), SMOKE):
        for cell in grid.cells():
            folder = tmp_path / cell.cell_id / "seed1"
            words = shlex.split(train_cli(cell, 1, grid.budget, folder))
            assert words[:3] == ["uv", "run", "apps/train.py"]
            assert train_app.parse(words[3:]) == train_command(cell, 1, grid.budget, folder)


def test_a_planner_cell_runs_as_apps_plan_does_and_fills_the_planner_columns(
    tmp_path: Path,
) -> None:
    grid = Grid(
        "plan-check",
        "RRT-Dubins on two level-1 tasks.",
        methods=("rrt-dubins",),
        envs=(LEVEL1,),
        seeds=(0,),
        budget=Budget(1, 0, 0, planner_tasks=2),
        paper_table="polamp",
    )
    (cell,) = grid.cells()
    assert cell.is_planner and run_trial(tmp_path, grid, cell, 0).action == "planned"
    result = json.loads((trial_dir(tmp_path, grid, cell, 0) / "results.json").read_text())
    assert result["tasks"] == 2 and result["settings"]["command"].startswith("uv run apps/plan.py")
    assert run_trial(tmp_path, grid, cell, 0).action == "skipped"
    write_tables(tmp_path, grid, tmp_path / "tables", "cmd")
    md = (tmp_path / "tables/tables.md").read_text()
    assert "| rrt-dubins | 0 | – | " in md and "| PT, s | paper |" in md and "| 18.3 |" in md
    assert "Curves:" not in md


def test_a_lyapunov_rrt_cell_drives_the_committed_controller(tmp_path: Path) -> None:
    from safenav_train.grids import DOGGO, LYAPUNOV_CONTROLLERS, SWEEP, lyapunov_controller
    from safenav_train.trials import plan_settings

    pytest.importorskip("torch")
    grid = Grid(
        "lyapunov-check",
        "Lyapunov-RRT on one SweepGoal task, on level 1 and on DoggoGoal.",
        methods=("lyapunov-rrt",),
        envs=(SWEEP, LEVEL1, DOGGO, "SafeNav/PolampLevel1Agile-v0"),
        seeds=(0,),
        budget=Budget(1, 0, 0, planner_tasks=1),
        paper_table="safety-gym",
    )
    cells = grid.cells()
    assert [c.env for c in cells] == [SWEEP, LEVEL1, DOGGO]  # where a controller is committed
    # DoggoGoal's tree runs without inflation (its disc + 0.15 m overlaps the start keep-outs)
    doggo = shlex.split(plan_settings(cells[2], 0, grid.budget)["command"])
    assert doggo[doggo.index("--inflation") + 1] == "0.0"
    assert "--inflation" not in plan_settings(cells[0], 0, grid.budget)["command"]
    assert run_trial(tmp_path, grid, cells[0], 0).action == "planned"
    result = json.loads((trial_dir(tmp_path, grid, cells[0], 0) / "results.json").read_text())
    command = shlex.split(result["settings"]["command"])
    stem = command[command.index("--lyapunov.controller") + 1]
    assert stem == LYAPUNOV_CONTROLLERS[SWEEP] and (ROOT / (stem + ".json")).is_file()
    assert result["settings"]["lyapunov"]["monitor_step"] == 0.2  # the Goal family's steps
    assert result["tasks"] == 1 and result["planned_sr"] == 100.0
    with pytest.raises(ValueError, match="is missing"):
        lyapunov_controller(SWEEP, root=tmp_path)
    with pytest.raises(ValueError, match="no controller for 'SafeNav/PolampLevel1Agile-v0'"):
        lyapunov_controller("SafeNav/PolampLevel1Agile-v0")
