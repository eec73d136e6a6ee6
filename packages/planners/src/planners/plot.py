"""A plan on its map: the planned path, optionally the tree, and the path the car drove."""

from __future__ import annotations

import os
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: files only

import matplotlib.pyplot as plt
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from planners.planning import PlanResult
from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.dataset import PolampTask
from safenav_envs.polamp.maps import PolampMap
from safenav_envs.polamp.plot import plot_polamp

__all__ = ["plot_plan"]


def plot_plan(
    world: PolampMap,
    config: PolampConfig,
    task: PolampTask,
    result: PlanResult,
    episode: Any | None = None,
    *,
    title: str | None = None,
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Draw ``result`` for ``task``: the tree's edges (thin grey, when the plan kept them), the
    planned path (dashed blue) and the driven episode's rear-axle trace with car footprints
    (``episode``: a :class:`~safenav_envs.polamp.driver.DrivenEpisode`, or None). Saves a PNG
    when ``path`` is given and returns the figure (close it with ``plt.close(fig)``)."""
    fig, ax = plt.subplots(figsize=(6.5, 6.5), dpi=100)
    if len(result.tree_edges):
        ax.add_collection(
            LineCollection(list(result.tree_edges), colors="0.6", linewidths=0.4, zorder=1)
        )
    plot_polamp(
        world,
        config,
        task=task,
        trajectory=None if episode is None else episode.states,
        footprint_every=15,
        title=title,
        ax=ax,
    )
    if len(result.states):
        ax.plot(
            result.states[:, 0],
            result.states[:, 1],
            "--",
            color="tab:blue",
            lw=1.4,
            label=f"plan ({result.status}, {result.path_length:.1f} m)",
            zorder=5,
        )
        ax.legend(loc="upper right", fontsize=7)
    if path is not None:
        fig.savefig(path, bbox_inches="tight")
    return fig
