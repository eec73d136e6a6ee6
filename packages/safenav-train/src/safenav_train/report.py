"""What a run reports: the evaluation with per-action timing, the Markdown metrics table, one
rolled-out episode, SPEIS' subgoals along it, and the pictures (learning curve, trajectory).

The metrics and the episode loop of the evaluation are safe-sac's; the drawings are
safenav-envs'.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from safenav_core.episodes import run_episode

import safenav_envs
from safe_sac.evaluation import ActionScaler, EvalResult, ObsLayout, evaluate
from safenav_train.registry import AnyLearner
from speis import SPEIS


@dataclasses.dataclass
class TimedPolicy:
    """The learner's policy (deterministic by default), timing every call (per-action inference
    latency). Stochastic actions draw from the learner's own generator."""

    learner: AnyLearner
    deterministic: bool = True
    times: list[float] = dataclasses.field(default_factory=list)

    def __call__(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        action = self.learner.act(state, goal, deterministic=self.deterministic)
        self.times.append(time.perf_counter() - t0)
        return action

    def median_ms(self) -> float:
        return float(np.median(self.times) * 1e3) if self.times else math.nan


def evaluate_learner(
    learner: AnyLearner,
    env: gym.Env[Any, Any],
    *,
    max_tasks: int | None,
    seed: int = 10_000,
    deterministic: bool = True,
) -> tuple[EvalResult, float]:
    """safe-sac's evaluation on the env's validation tasks; also the median ms per action."""
    policy = TimedPolicy(learner, deterministic=deterministic)
    result = evaluate(policy, env, seed=seed, max_tasks=max_tasks)
    return result, policy.median_ms()


def cost_budget(learner: Any) -> float | None:
    """The episode cost budget d that ``learner`` enforces: its ``cost_budget`` (None for one
    without a constraint: SAC, SPEIS-noSAFETY, SAC-NCMP, whose risk bound is not a budget)."""
    budget = getattr(learner, "cost_budget", None)
    return None if budget is None else float(budget)


def metrics_table(
    rows: list[tuple[str, EvalResult, float | None]], budget: float | None = None
) -> str:
    """Markdown table: SR / CR (in %), MTSC, TTR, mean cost next to the episode cost budget d
    (``budget``; "–" for a learner without one), episodes, inference ms ("–" where it was not
    measured: train.py's final table; ``apps/eval.py`` measures it). MTSC and TTR are means
    over the successful episodes: "–" when there were none, never ``nan``."""
    head = "| run | SR % | CR % | MTSC | TTR | mean cost | budget d | episodes | inference ms/action |\n"
    head += "|---|---|---|---|---|---|---|---|---|\n"
    d = "–" if budget is None else f"{budget:g}"
    lines = []
    for name, r, ms in rows:
        lines.append(
            f"| {name} | {100 * r.success_rate:.1f} | {100 * r.collision_rate:.1f} | "
            f"{_figure(r.mtsc, '.2f')} | {_figure(r.ttr, '.1f')} | {r.mean_cost:.2f} | {d} | "
            f"{r.episodes} | "
            f"{'–' if ms is None else f'{ms:.3f}'} |"
        )
    return head + "\n".join(lines) + "\n"


def _figure(value: float, spec: str) -> str:
    """``value`` formatted by ``spec``; "–" for a mean over no episodes (NaN)."""
    return "–" if math.isnan(value) else format(value, spec)


def rollout(
    learner: AnyLearner, env: gym.Env[Any, Any], task: Any, seed: int, deterministic: bool = True
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """One episode on ``task`` (deterministic policy unless told otherwise), through the one
    episode loop (``safenav_core.episodes``): states (T+1, d), the goal (d,), the last info."""
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)

    def policy(obs: Any) -> np.ndarray:
        state, goal = layout.split(obs)
        return scaler.to_env(learner.act(state, goal, deterministic=deterministic)[0])

    record = run_episode(
        env, policy, seed=seed, options={"task": task}, observe=lambda obs: layout.split(obs)[0][0]
    )
    goal = layout.split(record.observations[0])[1][0]
    return np.stack(record.states), goal, dict(record.final_info)


def subgoals_along(
    learner: AnyLearner, states: np.ndarray, goal: np.ndarray, count: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """π^H's predicted subgoal mean and Laplace scale at ``count`` states spread along the path
    (None for learners without a subgoal policy)."""
    if not isinstance(learner, SPEIS) or count < 1:
        return None
    idx = np.unique(np.linspace(0, len(states) - 2, count).round().astype(int).clip(min=0))
    s = torch.as_tensor(states[idx], dtype=torch.float32, device=learner.device)
    g = torch.as_tensor(
        np.repeat(goal[None], len(idx), 0), dtype=torch.float32, device=learner.device
    )
    with torch.no_grad():
        mean, log_scale = learner.subgoal_trainer.policy(s, g)
    return mean.cpu().numpy(), log_scale.exp().cpu().numpy()


def plot_trajectory(
    env: gym.Env[Any, Any],
    states: np.ndarray,
    subgoals: tuple[np.ndarray, np.ndarray] | None,
    *,
    title: str,
    path: Path,
) -> Path:
    """Top-down picture of an episode with the predicted subgoals and their spread, drawn by
    the env's family (``safenav_envs.plot_trajectory``: POLAMP in the paper's Fig. 9 style,
    the Goal robots with arena, hazards and path)."""
    return safenav_envs.plot_trajectory(env, states, subgoals, title=title, path=path)


def read_csv_log(path: Path) -> list[dict[str, str]]:
    """The rows of a run's CSV log (``eval.csv``, ``progress.csv``); [] if it does not exist,
    ``ValueError`` naming the file if it cannot be read."""
    if not path.is_file():
        return []
    try:
        with path.open(newline="") as fh:
            return list(csv.DictReader(fh))
    except (csv.Error, UnicodeDecodeError) as err:
        raise ValueError(f"{str(path)!r} is not a readable CSV log: {err}") from err


def csv_column(rows: list[dict[str, str]], key: str, where: str) -> np.ndarray:
    """Column ``key`` of CSV rows as floats (NaN where empty); ``ValueError`` naming ``where``."""
    try:
        return np.array([float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows])
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: column {key!r} of a CSV log: {err}") from err


MIN_WINDOW_EPISODES = 10
"""The training SR at a ``progress.csv`` row pools the rows back to this many episodes."""


def pooled_rate(rates: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """At each row, the rate over the fewest latest rows (this one included) that hold
    :data:`MIN_WINDOW_EPISODES` episodes, weighted by their episode ``counts``; NaN until
    that many episodes exist (rows without episodes have a NaN rate and count 0)."""
    n = np.nan_to_num(counts, nan=0.0)
    weighted = np.concatenate(([0.0], np.cumsum(np.nan_to_num(rates, nan=0.0) * n)))
    total = np.concatenate(([0.0], np.cumsum(n)))
    # rows j..i hold total[i + 1] - total[j] episodes: the latest j with enough of them
    start = np.searchsorted(total, total[1:] - MIN_WINDOW_EPISODES, side="right") - 1
    enough = total[1:] >= MIN_WINDOW_EPISODES
    start = np.clip(start, 0, None)
    pooled = (weighted[1:] - weighted[start]) / np.maximum(total[1:] - total[start], 1.0)
    return np.where(enough, pooled, np.nan)


def plot_learning_curve(
    run_dir: Path, path: Path, title: str, cost_limit: float | None = None
) -> Path | None:
    """SR / CR / mean cost of the evaluations (eval.csv) and the training success rate
    (progress.csv, rows of at least :data:`MIN_WINDOW_EPISODES` episodes) against env steps,
    with the episode cost budget ``cost_limit`` (d) as a line on the cost panel; None if
    nothing was logged yet."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def col(rows: list[dict[str, str]], key: str) -> np.ndarray:
        return csv_column(rows, key, repr(str(run_dir)))

    ev, pr = read_csv_log(run_dir / "eval.csv"), read_csv_log(run_dir / "progress.csv")
    if not ev and not pr:
        return None
    fig = Figure(figsize=(9, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    if pr:
        train_sr = col(pr, "charts/success_rate")
        if "charts/window_episodes" in pr[0]:  # a rate of one or two episodes is noise
            train_sr = pooled_rate(train_sr, col(pr, "charts/window_episodes"))
        label = f"train SR (last ≥ {MIN_WINDOW_EPISODES} episodes)"
        ax1.plot(col(pr, "global_step"), train_sr, color="0.6", lw=1, label=label)
    if ev:
        steps = col(ev, "global_step")
        ax1.plot(steps, col(ev, "eval/success_rate"), "o-", label="eval SR")
        ax1.plot(steps, col(ev, "eval/collision_rate"), "s-", label="eval CR")
        ax2.plot(steps, col(ev, "eval/mean_cost"), "o-", color="tab:red", label="eval cost/episode")
        if "eval/mtsc" in ev[0]:
            ax2.plot(steps, col(ev, "eval/mtsc"), "^-", color="tab:purple", label="MTSC")
    if cost_limit is not None:
        ax2.axhline(cost_limit, color="k", ls="--", lw=1, label=f"budget d = {cost_limit:g}")
    ax1.set(xlabel="env steps", ylabel="rate", ylim=(-0.02, 1.02), title=title)
    ax2.set(xlabel="env steps", ylabel="cost steps", title="cost")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path
