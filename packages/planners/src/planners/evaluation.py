"""Plan and drive an env's validation tasks, and the paper's table row from the outcomes.

    from planners.evaluation import evaluate_run, summarize
    outcomes = evaluate_run("SafeNav/PolampLevel1-v0", run=0, seed=0, max_tasks=5)
    summarize(outcomes)["sr"]

One *run* plans every task once with one OMPL seed, in one process (OMPL's seed is
process-wide and can be set once: :func:`~planners.planning.seed_process`).
:func:`evaluate_runs` starts one fresh process per run (seed ``seed + run``), ``workers`` at a
time, so runs are independent and each is reproducible alone.

Metrics, as the learners' evaluation computes them (``safe_sac.evaluation.evaluate``): task k is
reset with seed ``10_000 + k``; an episode succeeds when the env reports ``is_success`` and no
collision happened; SR and CR are over all (task, run) pairs, a plan that was not found counting
as a failure without a collision; MTSC is the mean number of steps with cost among the
successful episodes, TTR their mean length in steps; PT is the planner's wall time alone
(median and 90th percentile over all plans, found or not).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from safenav_core import metrics

from planners.planning import PlannerConfig, plan, seed_process
from planners.tracking import TrackerConfig, track

__all__ = [
    "EVAL_SEED",
    "TaskOutcome",
    "evaluate_run",
    "evaluate_runs",
    "summarize",
]

EVAL_SEED = 10_000
"""Task k is reset with ``EVAL_SEED + k``, the seed the learners are evaluated with."""


@dataclass(frozen=True)
class TaskOutcome:
    """One task planned and driven once."""

    task: int
    """Index in the env's validation tasks."""
    run: int
    seed: int
    """The OMPL seed of the run's process."""
    status: str
    """The plan's :attr:`~planners.planning.PlanResult.status`."""
    planning_time: float
    tree_size: int
    path_length: float
    success: bool
    collision: bool
    steps: int
    """Env steps driven (0 without a plan)."""
    cost_steps: int
    """Steps with ``info["cost"] > 0``."""
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def of_plan(
        cls,
        k: int,
        run: int,
        seed: int,
        result: Any,
        *,
        success: bool = False,
        collision: bool = False,
        steps: int = 0,
        cost_steps: int = 0,
        message: str | None = None,
    ) -> TaskOutcome:
        """Task ``k``'s outcome from its plan ``result`` (a :class:`~planners.planning.PlanResult`)
        and what driving it gave (the defaults: not driven); ``message`` defaults to the plan's."""
        return cls(
            task=k,
            run=run,
            seed=seed,
            status=result.status,
            planning_time=result.planning_time,
            tree_size=result.tree_size,
            path_length=result.path_length,
            success=success,
            collision=collision,
            steps=steps,
            cost_steps=cost_steps,
            message=result.message if message is None else message,
        )


def _tasks(env: Any, max_tasks: int | None) -> list[Any]:
    tasks = list(env.unwrapped.validation_tasks())
    if max_tasks is not None:
        if isinstance(max_tasks, bool) or not isinstance(max_tasks, int) or max_tasks < 1:
            raise ValueError(f"max_tasks must be None or an int >= 1, got {max_tasks!r}")
        tasks = tasks[:max_tasks]
    return tasks


def evaluate_run(
    env_id: str,
    *,
    run: int = 0,
    seed: int = 0,
    max_tasks: int | None = None,
    planner: PlannerConfig | None = None,
    tracker: TrackerConfig | None = None,
    on_task: Callable[[int], None] | None = None,
    plot_dir: str | None = None,
    plots: int = 0,
) -> list[TaskOutcome]:
    """Plan and drive the first ``max_tasks`` validation tasks of ``env_id`` (all by default)
    in this process, after :func:`~planners.planning.seed_process` ``(seed)``.

    ``on_task(1)`` is called after each task (a progress bar). With ``plot_dir``, the first
    ``plots`` tasks are drawn there (``task_<k>_run_<run>.png``: tree, plan, driven path)."""
    import gymnasium as gym

    import safenav_envs  # noqa: F401  (registers the ids)

    seed_process(seed)
    env = gym.make(env_id)
    inner: Any = env.unwrapped
    if not hasattr(inner, "world") or not hasattr(inner, "validation_tasks"):
        raise ValueError(f"the planners drive POLAMP envs; {env_id!r} is not one")
    planner = planner or PlannerConfig()
    tracker = tracker or TrackerConfig()
    out = []
    for k, task in enumerate(_tasks(env, max_tasks)):
        draw = plot_dir is not None and k < plots
        result = plan(
            inner.world, inner.config.vehicle, task.start, task.goal, planner, keep_tree=draw
        )
        episode = track(env, task, result, tracker, seed=EVAL_SEED + k) if result.solved else None
        collided = episode is not None and bool(episode.collisions.any())
        if episode is None:
            out.append(TaskOutcome.of_plan(k, run, seed, result))
        else:
            out.append(
                TaskOutcome.of_plan(
                    k,
                    run,
                    seed,
                    result,
                    success=episode.success and not collided,
                    collision=collided,
                    steps=len(episode.actions),
                    cost_steps=int((episode.costs > 0).sum()),
                )
            )
        if draw:
            import matplotlib.pyplot as plt

            from planners.plot import plot_plan

            outcome = out[-1]
            verdict = (
                "success" if outcome.success else ("collision" if outcome.collision else "fail")
            )
            fig = plot_plan(
                inner.world,
                inner.config,
                task,
                result,
                episode,
                title=f"{env_id} task {k}, {planner.planner} run {run}: {verdict}, "
                f"PT {result.planning_time * 1e3:.0f} ms",
                path=os.path.join(str(plot_dir), f"task_{k:03d}_run_{run}.png"),
            )
            plt.close(fig)
        if on_task is not None:
            on_task(1)
    env.close()
    return out


def evaluate_runs(
    env_id: str,
    *,
    runs: int = 1,
    seed: int = 0,
    max_tasks: int | None = None,
    planner: PlannerConfig | None = None,
    tracker: TrackerConfig | None = None,
    workers: int = 1,
    on_task: Callable[[int], None] | None = None,
    plot_dir: str | None = None,
    plots: int = 0,
    lyapunov: Any = None,
) -> list[TaskOutcome]:
    """:func:`evaluate_run` ``runs`` times, run r with seed ``seed + r``, each in a fresh Python
    process (``python -m planners.worker``, ``workers`` at once); outcomes in run order. Run 0
    draws its first ``plots`` tasks into ``plot_dir``. With ``planner.planner ==
    "lyapunov-rrt"``, ``lyapunov`` (a ``planners.lyapunov.evaluation.LyapunovRRTConfig``) names
    the controller and its table, and each run is
    ``planners.lyapunov.evaluation.evaluate_run`` (the ``[lyapunov]`` extra).

    Fresh interpreters (not ``multiprocessing``) so that OMPL's seed is set once per process and
    no ``if __name__ == "__main__"`` guard is needed in the caller. ``RuntimeError`` with the
    worker's error output when a run fails."""
    for name, value in (("runs", runs), ("workers", workers)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    request = {
        "env_id": env_id,
        "max_tasks": max_tasks,
        "plot_dir": plot_dir,
        "plots": plots,
        "planner": asdict(planner or PlannerConfig()),
        "tracker": asdict(tracker or TrackerConfig()),
        "lyapunov": None if lyapunov is None else asdict(lyapunov),
    }
    if (planner or PlannerConfig()).planner == "lyapunov-rrt" and lyapunov is None:
        raise ValueError("planner 'lyapunov-rrt' needs lyapunov=LyapunovRRTConfig(controller=...)")
    results: dict[int, list[TaskOutcome]] = {}
    lock = threading.Lock()

    def one(r: int) -> None:
        args = json.dumps({**request, "run": r, "seed": seed + r, "plots": plots if r == 0 else 0})
        proc = subprocess.Popen(
            [sys.executable, "-m", "planners.worker", args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout is not None and proc.stderr is not None
        outcomes: list[TaskOutcome] | None = None
        for line in proc.stdout:
            if line.startswith("task") and on_task is not None:
                with lock:
                    on_task(1)
            elif line.startswith("result "):
                outcomes = [TaskOutcome(**d) for d in json.loads(line[len("result ") :])]
        err = proc.stderr.read()
        if proc.wait() != 0 or outcomes is None:
            raise RuntimeError(f"planner run {r} (seed {seed + r}) failed:\n{err.strip()}")
        results[r] = outcomes

    with ThreadPoolExecutor(max_workers=min(workers, runs)) as pool:
        for future in [pool.submit(one, r) for r in range(runs)]:
            future.result()
    return [o for r in range(runs) for o in results[r]]


def summarize(outcomes: Sequence[TaskOutcome]) -> dict[str, Any]:
    """The paper's table row from outcomes: ``sr``, ``cr`` (percent), ``mtsc``, ``ttr``
    (steps; all four from :func:`safenav_core.metrics.summarize`, the learners' metrics),
    ``pt_median_s``, ``pt_p90_s``, ``planned_sr`` (percent of exact plans), ``tasks``,
    ``runs``, ``episodes``, ``mean_path_length`` (m, exact plans) and ``mean_tree_size``."""
    if not outcomes:
        raise ValueError("summarize needs at least one outcome")
    episodes = metrics.summarize(
        metrics.EpisodeOutcome(o.success, o.collision, o.steps, o.cost_steps) for o in outcomes
    )
    sr, cr = episodes.percent()
    times = np.array([o.planning_time for o in outcomes])
    exact = [o for o in outcomes if o.status == "exact"]
    return {
        "sr": sr,
        "cr": cr,
        "mtsc": episodes.mtsc,
        "ttr": episodes.ttr,
        "pt_median_s": float(np.median(times)),
        "pt_p90_s": float(np.percentile(times, 90)),
        "planned_sr": 100.0 * len(exact) / len(outcomes),
        "tasks": len({o.task for o in outcomes}),
        "runs": len({o.run for o in outcomes}),
        "episodes": len(outcomes),
        "mean_path_length": metrics.mean([o.path_length for o in exact]),
        "mean_tree_size": metrics.mean([float(o.tree_size) for o in outcomes]),
    }


def default_workers() -> int:
    """One worker per core (OMPL plans on one core)."""
    return max(1, os.cpu_count() or 1)
