"""In-process smoke test of apps/plan.py with two tasks, and its option checks."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest
from script_modules import load_app

from planners import PlannerConfig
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


def _tiny_controller(tmp_path: Path, env: str = "SafeNav/PointGoal-v0") -> str:
    """An untrained Lyapunov-TD3 for the obstacle-free state of ``env`` (PointGoal's, or a
    POLAMP car's in metres), and a table for it."""
    pytest.importorskip("torch")
    import gymnasium as gym
    import numpy as np

    from planners.lyapunov.learner import LyapunovTD3, LyapunovTD3Config
    from planners.lyapunov.roa import RoaTable, save_roa_table
    from planners.lyapunov.views import RelativeView, polamp_view
    from safe_sac import EnvDims

    if "Polamp" in env:
        inner = gym.make(env).unwrapped
        view = polamp_view(inner.config, inner.sim.world_half)  # type: ignore[attr-defined]
        width = int(inner.sim.obs_dim)  # type: ignore[attr-defined]
    else:
        view = RelativeView(position=(0, 1), keep=tuple(range(2, 16)), heading=(2, 3))
        width = 16
    config = LyapunovTD3Config(view=view, hidden_sizes=(8,), lyapunov_hidden_sizes=(8,))
    sink = view.sink(np.zeros((1, width)))
    learner = LyapunovTD3(EnvDims(width, width, 2), config, sink=sink, seed=0)
    stem = tmp_path / "controller"
    learner.save(stem)
    table = RoaTable(
        levels=np.array([1.0, 2.0]),
        radii=np.array([0.1, np.inf]),
        state_dim=view.dim,
        position_dims=2,
    )
    save_roa_table(table, tmp_path / "controller_roa")
    return str(stem)


@pytest.mark.parametrize("monitor", [True, False])
@pytest.mark.parametrize(
    ("env", "family", "paper_sr"),
    [("SafeNav/PointGoal-v0", "safety-gym", 100), ("SafeNav/PolampLevel1-v0", "polamp", 60)],
)
def test_lyapunov_rrt_plans_and_drives_a_task(
    tmp_path: Path, monitor: bool, env: str, family: str, paper_sr: float
) -> None:
    from planners.lyapunov.evaluation import FAMILY_STEPS, LyapunovRRTConfig

    stem = _tiny_controller(tmp_path, env)
    out = tmp_path / "plan"
    args = plan_app.Args(
        env=env,
        tasks=1,
        runs=1,
        plots=1,
        out=str(out),
        planner=PlannerConfig(planner="lyapunov-rrt"),
        lyapunov=LyapunovRRTConfig(controller=stem, monitor=monitor, n_max=400),
    )
    summary = plan_app.main(args)
    record = json.loads((out / "results.json").read_text())
    for key in RESULT_KEYS:  # NaN (no success: no MTSC) written as NaN
        assert record[key] == summary[key] or (math.isnan(record[key]) and math.isnan(summary[key]))
    assert record["planned_sr"] == 100.0 and record["pt_median_s"] > 0
    assert record["paper"]["sr"] == paper_sr  # the paper's Lyapunov-RRT row of this env
    settings = record["settings"]["lyapunov"]
    assert settings["monitor"] is monitor
    for name, value in FAMILY_STEPS[family].items():  # the family's steps, resolved
        assert settings[name] == value
    assert (out / "outcomes.csv").read_text().count("\n") == 2
    assert (out / "task_000_run_0.png").stat().st_size > 10_000


def test_lyapunov_rrt_options_are_refused_before_any_folder_is_made(tmp_path: Path) -> None:
    from planners.lyapunov.evaluation import LyapunovRRTConfig

    out = tmp_path / "never"
    lrrt = PlannerConfig(planner="lyapunov-rrt")
    cases = [
        (plan_app.Args(out=str(out), planner=lrrt, env="SafeNav/PointGoal-v0"), "controller"),
        (
            plan_app.Args(
                out=str(out),
                planner=lrrt,
                env="CartPole-v1",
                lyapunov=LyapunovRRTConfig(controller=str(tmp_path / "c")),
            ),
            "Goal tasks and the POLAMP levels",
        ),
        (
            plan_app.Args(
                out=str(out),
                planner=lrrt,
                env="SafeNav/PointGoal-v0",
                lyapunov=LyapunovRRTConfig(controller=str(tmp_path / "missing")),
            ),
            "does not exist",
        ),
    ]
    foreign = tmp_path / "foreign"
    (tmp_path / "foreign.json").write_text("{}")
    (tmp_path / "foreign.safetensors").write_bytes(b"")
    cases.append(
        (
            plan_app.Args(
                out=str(out),
                planner=lrrt,
                env="SafeNav/PolampLevel1-v0",
                lyapunov=LyapunovRRTConfig(controller=str(foreign), monitor=False),
            ),
            "field 'kind' is None, not a Lyapunov-RRT controller",
        )
    )
    for args, message in cases:
        with pytest.raises(ValueError, match=message):
            plan_app.main(args)
        assert not out.exists()
