"""What a training loop accumulates between two log rows and keeps across a resume: windows of
update metrics and finished training episodes, the epoch's episode costs, the last evaluation and
an evaluation still running in the background.

Any loop (off-policy or on-policy) feeds :class:`RunProgress` the same way: ``add_metrics`` with
each update's (or epoch hook's) metrics, ``add_episodes`` with the collector's
:class:`~safe_sac.collector.EpisodeStats`; ``progress_row`` turns the window into one row of
``progress.csv`` (namespaced ``charts/`` and ``perf/`` keys plus the learner's own) and clears it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from safe_sac.background import ForkedEvaluation, can_fork
from safe_sac.collector import EpisodeStats
from safe_sac.evaluation import EvalResult
from safe_sac.runlog import RunLogger

__all__ = ["RunProgress"]


class RunProgress:
    """The logging state of one run (its JSON-ready parts are in every checkpoint)."""

    def __init__(self) -> None:
        self.window: dict[str, list[float]] = {}
        """Metrics since the last progress row, by key."""
        self.window_episodes: list[list[float]] = []
        """[return, cost, length, success, collision] of the episodes since the last row."""
        self.epoch_costs: list[float] = []
        """Episode costs of the running epoch."""
        self.last_eval: dict[str, float] = {}
        """The namespaced metrics of the last logged evaluation."""
        self.pending_eval: tuple[int, int, ForkedEvaluation] | None = None
        """(env steps, updates, child) of an evaluation running in the background."""

    def add_metrics(self, metrics: Mapping[str, float]) -> None:
        for key, value in metrics.items():
            self.window.setdefault(key, []).append(float(value))

    def add_episodes(self, finished: Iterable[EpisodeStats]) -> None:
        for stats in finished:
            self.window_episodes.append(stats.as_list())
            self.epoch_costs.append(stats.episode_cost)

    def end_epoch(self, started: bool) -> float | None:
        """The epoch's mean episode cost (None before learning ``started`` or without
        episodes); starts the next epoch."""
        mean_cost = float(np.mean(self.epoch_costs)) if (self.epoch_costs and started) else None
        self.epoch_costs = []
        return mean_cost

    def progress_row(
        self, updates: int, episodes: int, elapsed: float, sps: float
    ) -> dict[str, Any]:
        """One ``progress.csv`` row from the window, which it clears."""
        eps = np.asarray(self.window_episodes, np.float64).reshape(-1, 5)
        nan = math.nan
        row: dict[str, Any] = {
            "updates": updates,
            "episodes": episodes,
            "time_s": round(elapsed, 3),
            "perf/sps": sps,
            "charts/episode_return": float(eps[:, 0].mean()) if len(eps) else nan,
            "charts/episode_cost": float(eps[:, 1].mean()) if len(eps) else nan,
            "charts/episode_length": float(eps[:, 2].mean()) if len(eps) else nan,
            "charts/success_rate": float(eps[:, 3].mean()) if len(eps) else nan,
            "charts/collision_rate": float(eps[:, 4].mean()) if len(eps) else nan,
            "charts/window_episodes": len(eps),
        }
        for key, values in sorted(self.window.items()):
            row[key] = float(np.mean(values))
        self.window = {}
        self.window_episodes = []
        return row

    def log_eval(self, logger: RunLogger, env_steps: int, updates: int, result: EvalResult) -> None:
        self.last_eval = result.metrics()
        logger.log("eval", env_steps, {"updates": updates, **self.last_eval})

    def collect_eval(self, logger: RunLogger, *, wait: bool) -> None:
        """Log the background evaluation once it is done (``wait``: wait for it)."""
        if self.pending_eval is None:
            return
        env_steps, updates, child = self.pending_eval
        if wait or child.ready():
            self.pending_eval = None
            self.log_eval(logger, env_steps, updates, child.result())

    def evaluate_now(
        self,
        logger: RunLogger,
        env_steps: int,
        updates: int,
        run_eval: Callable[[], EvalResult],
        *,
        background: bool,
    ) -> EvalResult | None:
        """An evaluation at ``env_steps``: the previous one is logged first, then ``run_eval``
        runs in a forked child (``background`` where :func:`~safe_sac.background.can_fork`;
        logged once done, None returned) or inline (logged and returned)."""
        self.collect_eval(logger, wait=True)  # the previous one, long done by now
        if background and can_fork():
            self.pending_eval = (env_steps, updates, ForkedEvaluation(run_eval))
            return None
        result = run_eval()
        self.log_eval(logger, env_steps, updates, result)
        return result

    def cancel_eval(self) -> None:
        """Stop a background evaluation that will not be logged (an error or an interrupt)."""
        if self.pending_eval is not None:
            self.pending_eval[2].cancel()
            self.pending_eval = None

    def state(self) -> dict[str, Any]:
        return {
            "window": self.window,
            "window_episodes": self.window_episodes,
            "epoch_costs": self.epoch_costs,
            "last_eval": self.last_eval,
        }

    def load_state(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state` (checked by :func:`~safe_sac.runfolder.check_trainer_state`)."""
        self.window = {k: list(v) for k, v in state["window"].items()}
        self.window_episodes = [list(e) for e in state["window_episodes"]]
        self.epoch_costs = list(state["epoch_costs"])
        self.last_eval = dict(state["last_eval"])
