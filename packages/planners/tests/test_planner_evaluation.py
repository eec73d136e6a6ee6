"""Plans driven in the simulator, the metrics, the worker processes and the report files."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import safenav_envs  # noqa: F401
from planners import PlanResult, TrackerConfig, plan, track
from planners.evaluation import TaskOutcome, evaluate_run, evaluate_runs, summarize
from planners.report import paper_row, polamp_env_ids, write_report

L1 = "SafeNav/PolampLevel1-v0"


def outcome(task: int, run: int = 0, **kw: object) -> TaskOutcome:
    base = dict(
        task=task,
        run=run,
        seed=run,
        status="exact",
        planning_time=0.1,
        tree_size=3,
        path_length=10.0,
        success=True,
        collision=False,
        steps=50,
        cost_steps=0,
    )
    return TaskOutcome(**{**base, **kw})  # type: ignore[arg-type]


def test_summarize_computes_the_papers_metrics_by_hand() -> None:
    outcomes = [
        outcome(0, steps=40, cost_steps=2, planning_time=0.1),
        outcome(1, steps=60, cost_steps=0, planning_time=0.3),
        outcome(2, success=False, collision=True, steps=20, cost_steps=5, planning_time=0.2),
        outcome(
            3, status="timeout", success=False, steps=0, planning_time=1.0, path_length=math.nan
        ),
    ]
    s = summarize(outcomes)
    assert s["sr"] == 50.0 and s["cr"] == 25.0
    assert s["mtsc"] == 1.0  # (2 + 0) / 2, successful episodes only
    assert s["ttr"] == 50.0  # (40 + 60) / 2
    assert s["pt_median_s"] == pytest.approx(0.25)
    assert s["pt_p90_s"] == pytest.approx(np.percentile([0.1, 0.3, 0.2, 1.0], 90))
    assert s["planned_sr"] == 75.0 and s["tasks"] == 4 and s["runs"] == 1
    with pytest.raises(ValueError, match="at least one"):
        summarize([])


def test_a_planned_path_is_driven_to_the_goal_in_the_env() -> None:
    env = gym.make(L1)
    inner = env.unwrapped
    task = inner.validation_tasks()[0]
    result = plan(inner.world, inner.config.vehicle, task.start, task.goal)
    episode = track(env, task, result)
    assert episode.success and not episode.collisions.any() and episode.terminated
    veh = inner.config.vehicle
    # the car's own limits: speed and steering never exceed them
    assert np.abs(episode.states[:, 3]).max() <= veh.max_speed + 1e-9
    assert np.abs(episode.states[:, 4]).max() <= veh.max_steer + 1e-9
    assert np.abs(episode.actions).max() <= 1.0
    with pytest.raises(ValueError, match="no|shape"):
        track(env, task, PlanResult("timeout", np.zeros((0, 3)), 1.0, 5, math.nan))
    with pytest.raises(ValueError, match="lookahead"):
        TrackerConfig(lookahead=0.0)


def test_evaluate_run_plans_and_drives_and_draws(tmp_path: object) -> None:
    outcomes = evaluate_run(L1, max_tasks=2, plot_dir=str(tmp_path), plots=1)
    assert [o.task for o in outcomes] == [0, 1]
    assert all(o.success and o.status == "exact" and o.steps > 0 for o in outcomes)
    pngs = sorted(p.name for p in tmp_path.iterdir())  # type: ignore[attr-defined]
    assert pngs == ["task_000_run_0.png"]
    with pytest.raises(ValueError, match="not one"):
        evaluate_run("SafeNav/SweepGoal-v0", max_tasks=1)


def test_runs_are_separate_processes_with_their_own_seeds() -> None:
    ticks: list[int] = []
    outcomes = evaluate_runs(L1, runs=2, seed=5, max_tasks=2, workers=2, on_task=ticks.append)
    assert [(o.run, o.seed, o.task) for o in outcomes] == [
        (0, 5, 0),
        (0, 5, 1),
        (1, 6, 0),
        (1, 6, 1),
    ]
    assert len(ticks) == 4
    with pytest.raises(RuntimeError, match="not one"):
        evaluate_runs("SafeNav/SweepGoal-v0", runs=1, max_tasks=1)
    with pytest.raises(ValueError, match="runs"):
        evaluate_runs(L1, runs=0)


def test_the_report_files_hold_the_required_keys(tmp_path: object) -> None:
    outcomes = [outcome(0), outcome(1, success=False, collision=True)]
    settings = {"env": L1, "planner": {"planner": "rrt-dubins"}}
    paths = write_report(tmp_path, summarize(outcomes), outcomes, settings)  # type: ignore[arg-type]
    record = json.loads(paths["results.json"].read_text())
    for key in (
        "sr",
        "cr",
        "mtsc",
        "ttr",
        "pt_median_s",
        "pt_p90_s",
        "planned_sr",
        "tasks",
        "runs",
    ):
        assert key in record
    assert record["paper"] == paper_row("rrt-dubins", L1) and record["paper"]["pt_median_s"] == 18.3
    assert "| rrt-dubins (paper) | 100.0 |" in paths["results.md"].read_text()
    assert len(paths["outcomes.csv"].read_text().splitlines()) == 3
    assert paper_row("rrt-star", L1) is None
    assert L1 in polamp_env_ids() and "SafeNav/PointGoal-v0" not in polamp_env_ids()
