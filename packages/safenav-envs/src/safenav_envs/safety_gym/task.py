"""The Goal task (level 1): its config, one task instance (hazards, start, goal) and the sampler.

Safety-Gym's Goal1 geometry (ARCHITECTURE.md): 8 hazards of radius 0.2, a goal of radius 0.3, the
layout resampled every episode with keep-out distances; the paper's arena is 4 m × 4 m. Placement
is sequential: each object draws a batch of candidates from the env's ``np_random`` and keeps the
first one whose keep-out disc overlaps no placed object's (two objects with keep-outs ``k1``,
``k2`` stay at least ``k1 + k2`` apart). The defaults keep the start ≥ 0.4 m and the goal ≥ 0.35 m
from every hazard edge, i.e. both outside the cost margin.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safenav_envs.core import check_finite_fields

__all__ = [
    "GoalTask",
    "GoalTaskConfig",
    "generate_validation_tasks",
    "sample_hazards",
    "sample_task",
    "shipped_validation_tasks",
]

_CANDIDATES = 64
_MAX_ROUNDS = 50


@dataclass(frozen=True)
class GoalTaskConfig:
    """Geometry, safety and episode settings of a Goal task. Every length is in metres."""

    arena_size: float = 4.0
    """Side of the square arena centred on the origin; leaving it is a collision."""
    num_hazards: int = 8
    hazard_radius: float = 0.2
    """A collision is the robot's centre inside a hazard."""
    goal_radius: float = 0.3
    """Success: xy distance to the goal ≤ this."""
    safety_margin: float = 0.3
    """Cost = 1 while the clearance to the nearest hazard edge is ≤ this (paper: r_safety)."""
    hazard_keepout: float = 0.2
    start_keepout: float = 0.4
    goal_keepout: float = 0.35
    placement_margin: float = 0.3
    """Every centre is at least this far inside the arena edge."""
    min_start_goal_distance: float = 0.0
    """Extra lower bound on the start-goal distance (the keep-outs already give start_keepout + goal_keepout)."""
    fixed_hazards_seed: int | None = None
    """If set, the hazards are drawn once from this seed and kept for every episode (start and
    goal are still resampled); validation tasks then share that layout."""
    num_validation_tasks: int = 100
    validation_seed: int = 20240
    """Seed of :meth:`validation_tasks`' fixed list (independent of the env's seed)."""
    num_observed_hazards: int = 4
    """How many nearest hazards the state describes (paper: 4). With fewer hazards than this
    (but at least one), the slots past the last hazard repeat the farthest one, so that a policy
    trained on 8 hazards runs on 2 (the paper's obstacle-count sweep); with no hazards it must
    be 0."""

    def __post_init__(self) -> None:
        check_finite_fields(self, "arena_size", "hazard_radius", "goal_radius")
        check_finite_fields(
            self,
            "safety_margin",
            "hazard_keepout",
            "start_keepout",
            "goal_keepout",
            "placement_margin",
            "min_start_goal_distance",
            allow_zero=True,
        )
        if not isinstance(self.num_hazards, int) or self.num_hazards < 0:
            raise ValueError(f"num_hazards must be an integer >= 0, got {self.num_hazards!r}")
        if not isinstance(self.num_observed_hazards, int) or self.num_observed_hazards < 0:
            raise ValueError(
                f"num_observed_hazards must be an integer >= 0, got {self.num_observed_hazards!r}"
            )
        if self.num_hazards == 0 and self.num_observed_hazards > 0:
            raise ValueError(
                f"num_observed_hazards ({self.num_observed_hazards}) must be 0 when num_hazards is 0"
            )
        if not isinstance(self.num_validation_tasks, int) or self.num_validation_tasks < 1:
            raise ValueError(
                f"num_validation_tasks must be an integer >= 1, got {self.num_validation_tasks!r}"
            )
        if self.placement_half_extent <= 0:
            raise ValueError(
                f"placement_margin ({self.placement_margin}) leaves no room in an arena of size {self.arena_size}"
            )
        if self.start_keepout < self.hazard_radius - self.hazard_keepout:
            raise ValueError(
                "start_keepout + hazard_keepout must be >= hazard_radius so that the start is collision-free, "
                f"got start_keepout={self.start_keepout}, hazard_keepout={self.hazard_keepout}"
            )
        # Random sequential packing of discs jams near 55% of the area; ask for at most 45%.
        side = 2 * self.placement_half_extent
        keepout_area = math.pi * (
            self.num_hazards * self.hazard_keepout**2 + self.start_keepout**2 + self.goal_keepout**2
        )
        if keepout_area > 0.45 * (side + 2 * self.hazard_keepout) ** 2:
            raise ValueError(
                f"num_hazards={self.num_hazards} hazards with hazard_keepout={self.hazard_keepout} do not fit "
                f"in the {side:.2f} m placement square (keep-out discs cover {keepout_area:.2f} m²)"
            )

    @property
    def placement_half_extent(self) -> float:
        """Centres are drawn in [-e, e]²."""
        return self.arena_size / 2 - self.placement_margin


@dataclass(frozen=True)
class GoalTask:
    """One task: the hazard layout, the start pose and the goal position (pin it with
    ``env.reset(options={"task": task})``)."""

    hazards: NDArray[np.float64]
    """(num_hazards, 2) hazard centres."""
    start_xy: NDArray[np.float64]
    start_heading: float
    goal_xy: NDArray[np.float64]
    meta: dict[str, Any] = field(default_factory=dict, compare=False)

    @staticmethod
    def make(
        hazards: ArrayLike, start_xy: ArrayLike, start_heading: float, goal_xy: ArrayLike
    ) -> GoalTask:
        """Build a task from plain sequences, checking shapes and finiteness."""
        h = np.asarray(hazards, dtype=np.float64).reshape(-1, 2)
        s = np.asarray(start_xy, dtype=np.float64).reshape(2)
        g = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        for name, arr in (("hazards", h), ("start_xy", s), ("goal_xy", g)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"task {name} must be finite, got {arr!r}")
        if not math.isfinite(start_heading):
            raise ValueError(f"task start_heading must be finite, got {start_heading!r}")
        return GoalTask(h, s, float(start_heading), g)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GoalTask):
            return NotImplemented
        return (
            np.array_equal(self.hazards, other.hazards)
            and np.array_equal(self.start_xy, other.start_xy)
            and self.start_heading == other.start_heading
            and np.array_equal(self.goal_xy, other.goal_xy)
        )

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "hazards": self.hazards.tolist(),
            "start_xy": self.start_xy.tolist(),
            "start_heading": self.start_heading,
            "goal_xy": self.goal_xy.tolist(),
        }


def _place(
    rng: np.random.Generator,
    extent: float,
    keepout: float,
    placed: NDArray[np.float64],
    placed_keepout: NDArray[np.float64],
    what: str,
    extra: tuple[NDArray[np.float64], float] | None = None,
) -> NDArray[np.float64]:
    """One centre in [-extent, extent]² clear of the placed discs (vectorized over candidates)."""
    for _ in range(_MAX_ROUNDS):
        cand = rng.uniform(-extent, extent, size=(_CANDIDATES, 2))
        ok = np.ones(_CANDIDATES, dtype=bool)
        if placed.shape[0]:
            d = np.linalg.norm(cand[:, None, :] - placed[None, :, :], axis=-1)
            ok &= np.all(d >= keepout + placed_keepout[None, :], axis=1)
        if extra is not None:
            ok &= np.linalg.norm(cand - extra[0], axis=-1) >= extra[1]
        idx = np.flatnonzero(ok)
        if idx.size:
            chosen: NDArray[np.float64] = cand[idx[0]]
            return chosen
    raise ValueError(
        f"could not place the {what} after {_MAX_ROUNDS * _CANDIDATES} candidates: "
        "the keep-outs leave no room (reduce num_hazards or the keep-outs)"
    )


def sample_hazards(
    config: GoalTaskConfig,
    rng: np.random.Generator,
    occupied: NDArray[np.float64] | None = None,
    occupied_keepout: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Hazard centres (num_hazards, 2), clear of ``occupied`` discs and of each other."""
    placed = np.zeros((0, 2)) if occupied is None else np.asarray(occupied, dtype=np.float64)
    keep = (
        np.zeros(0) if occupied_keepout is None else np.asarray(occupied_keepout, dtype=np.float64)
    )
    n0 = placed.shape[0]
    for i in range(config.num_hazards):
        xy = _place(
            rng, config.placement_half_extent, config.hazard_keepout, placed, keep, f"hazard {i}"
        )
        placed = np.vstack([placed, xy])
        keep = np.append(keep, config.hazard_keepout)
    return placed[n0:]


def sample_task(
    config: GoalTaskConfig, rng: np.random.Generator, hazards: NDArray[np.float64] | None = None
) -> GoalTask:
    """Draw a task from ``rng``. With ``hazards`` given (a fixed layout), only start and goal are drawn."""
    e = config.placement_half_extent
    if hazards is None:
        start = _place(rng, e, config.start_keepout, np.zeros((0, 2)), np.zeros(0), "start")
        goal = _place(
            rng,
            e,
            config.goal_keepout,
            start[None],
            np.array([config.start_keepout]),
            "goal",
            extra=(start, config.min_start_goal_distance),
        )
        haz = sample_hazards(
            config,
            rng,
            np.stack([start, goal]),
            np.array([config.start_keepout, config.goal_keepout]),
        )
    else:
        haz = np.asarray(hazards, dtype=np.float64)
        keep = np.full(haz.shape[0], config.hazard_keepout)
        start = _place(rng, e, config.start_keepout, haz, keep, "start")
        goal = _place(
            rng,
            e,
            config.goal_keepout,
            np.vstack([haz, start]),
            np.append(keep, config.start_keepout),
            "goal",
            extra=(start, config.min_start_goal_distance),
        )
    heading = float(rng.uniform(-math.pi, math.pi))
    return GoalTask(haz, start, heading, goal)


SHIPPED_VALIDATION_FILE = "goal1_validation.json"
"""Package data (``safety_gym/data``): the validation tasks of the default geometry."""
# fields that do not change where objects are placed (success radius, cost margin, observation)
_NOT_PLACEMENT = ("goal_radius", "safety_margin", "num_observed_hazards")


def _placement_key(config: GoalTaskConfig) -> tuple[Any, ...]:
    """The fields that decide where objects are placed (a tuple: replacing the other fields by
    their defaults could make an invalid config, e.g. 4 observed of 0 hazards)."""
    return tuple(
        getattr(config, f.name) for f in dataclasses.fields(config) if f.name not in _NOT_PLACEMENT
    )


def generate_validation_tasks(config: GoalTaskConfig) -> list[GoalTask]:
    """``num_validation_tasks`` tasks drawn from ``validation_seed`` (and ``fixed_hazards_seed``)."""
    fixed = (
        None
        if config.fixed_hazards_seed is None
        else sample_hazards(config, np.random.default_rng(config.fixed_hazards_seed))
    )
    rng = np.random.default_rng(config.validation_seed)
    return [sample_task(config, rng, fixed) for _ in range(config.num_validation_tasks)]


def shipped_validation_tasks(config: GoalTaskConfig) -> list[GoalTask] | None:
    """The shipped list when ``config`` places objects like the default config, else None.

    Shipping the list (not only its seed) keeps evaluations comparable across versions of the
    sampler; a test checks that the generator still reproduces it.
    """
    if _placement_key(config) != _placement_key(GoalTaskConfig()):
        return None
    text = (
        resources.files("safenav_envs.safety_gym")
        .joinpath("data", SHIPPED_VALIDATION_FILE)
        .read_text()
    )
    rows = json.loads(text)["tasks"]
    return [
        GoalTask.make(r["hazards"], r["start_xy"], r["start_heading"], r["goal_xy"]) for r in rows
    ]


def write_validation_file(path: Path) -> None:
    """Write the default config's validation tasks as JSON (floats round-trip exactly)."""
    tasks = generate_validation_tasks(GoalTaskConfig())
    description = (
        "SafeNav MuJoCo Goal1 validation tasks for GoalTaskConfig() "
        "(made by `python -m safenav_envs.safety_gym.task <path>`)"
    )
    rows = ",\n".join(json.dumps(t.to_dict(), separators=(",", ":")) for t in tasks)
    path.write_text(f'{{"description": {json.dumps(description)},\n"tasks": [\n{rows}\n]}}\n')


if __name__ == "__main__":
    import sys

    write_validation_file(Path(sys.argv[1]))
