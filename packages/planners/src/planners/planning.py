"""RRT with Dubins steering and RRT* on OMPL, for the POLAMP car on its map.

    from safenav_envs.polamp.dataset import dataset_vehicle, validation_tasks
    from safenav_envs.polamp.maps import load_builtin_map
    from planners import PlannerConfig, plan

    task = validation_tasks(1)[0]
    result = plan(world, vehicle, task.start, task.goal, PlannerConfig())
    result.status, result.planning_time, result.states.shape

The state space is OMPL's ``DubinsStateSpace`` (forward-only car, turning radius from the car:
``VehicleConfig.min_turning_radius`` = L / tan γ_max for the paper's car) bounded by the map, or
plain R² (``space="r2"``: a disc robot, for the RRT* tree under Lyapunov-RRT). Validity is the
car's exact footprint (:class:`~planners.footprint.FootprintChecker`), or the disc
(:class:`~planners.footprint.DiscChecker`), optionally inflated.

OMPL 2.x pitfalls handled here: states come from ``space.allocState()`` (no ``ScopedState``);
yaw is wrapped into [−π, π] (outside it OMPL calls the start invalid); "solved" means
``haveExactSolutionPath()`` (the status is true for approximate solutions too); RRT* stops at its
first solution through an infinite cost threshold; OMPL's random seed can be set only once per
process, before the first planner is made (:func:`seed_process`), so a run of many plans is
reproducible as a whole, in the same order, in a fresh process.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from planners.footprint import DiscChecker, FootprintChecker
from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.maps import PolampMap

__all__ = [
    "PLANNERS",
    "PlanResult",
    "PlannerConfig",
    "PointChecker",
    "plan",
    "plan_r2",
    "process_seed",
    "seed_process",
]

PLANNERS = ("rrt-dubins", "rrt-star", "lyapunov-rrt")
"""The planner names :class:`PlannerConfig` accepts. ``"lyapunov-rrt"`` is evaluated by
:mod:`planners.lyapunov.evaluation` (its tree is RRT* in R², a learned controller drives it);
:func:`plan` given it plans that tree."""

PlanStatus = Literal["exact", "approximate", "timeout", "infeasible"]

_SEED: list[int] = []  # the one seed this process gave OMPL (empty: none yet)
_PLANNED: list[bool] = []  # non-empty once a plan was made
_LOG_QUIET: list[bool] = []


def _ompl() -> tuple[Any, Any, Any]:
    """OMPL's base, geometric and util modules, with its log set to warnings (imported lazily:
    a user of the footprint checker alone never loads OMPL)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if not _LOG_QUIET:
        ou.setLogLevel(ou.LOG_ERROR)
        _LOG_QUIET.append(True)
    return ob, og, ou


def seed_process(seed: int) -> None:
    """Give OMPL's random number generator its seed, once per process, before any plan.

    OMPL derives every planner's generator from one process-wide seed, which takes effect only
    before the first generator exists; it is given ``seed + 1`` (OMPL replaces 0 by 1). Calling this again with the same seed does nothing;
    with another seed, or after a plan was made unseeded, it raises ``RuntimeError`` (start a
    new process per seed instead)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31 - 1:
        raise ValueError(f"seed must be an integer in [0, 2**31 - 1), got {seed!r}")
    if _SEED:
        if _SEED[0] != seed:
            raise RuntimeError(
                f"OMPL's seed is already {_SEED[0]} in this process; it can be set only once "
                f"(asked for {seed}): run each planner seed in its own process"
            )
        return
    if _PLANNED:
        raise RuntimeError(
            "a plan was already made in this process without a seed; OMPL takes its seed only "
            "before the first plan: call seed_process first"
        )
    _, _, ou = _ompl()
    ou.RNG.setSeed(seed + 1)  # OMPL refuses 0 (it takes 1 instead): seeds 0 and 1 would agree
    _SEED.append(seed)


def process_seed() -> int | None:
    """The seed :func:`seed_process` gave OMPL in this process (None: unseeded)."""
    return _SEED[0] if _SEED else None


@dataclass(frozen=True)
class PlannerConfig:
    """How to plan. The defaults are RRT on the Dubins car, stopping at the first exact path."""

    planner: Literal["rrt-dubins", "rrt-star", "lyapunov-rrt"] = "rrt-dubins"
    """``"rrt-dubins"`` (OMPL's geometric RRT), ``"rrt-star"`` (OMPL's RRT*) or
    ``"lyapunov-rrt"`` (RRT* in R² under a learned controller: ``planners.lyapunov``)."""
    space: Literal["dubins", "r2"] = "dubins"
    """``"dubins"``: (x, y, θ) of the rear axle, forward-only Dubins curves; ``"r2"``: (x, y) of
    a disc robot with straight edges (RRT* only)."""
    time_limit: float = 30.0
    """Wall-clock budget of one plan, s; a plan not found by then ends as ``"timeout"`` (or
    ``"approximate"``). RRT's planning times are heavy-tailed (p90 3.2 s on level 2 against a
    median of 0.34 s, ``docs/RESULTS.md``, planners): 30 s leaves room for the tail."""
    max_iterations: int | None = None
    """RRT* only: also stop after this many iterations (the paper's Lyapunov-RRT: 18000)."""
    stop_at_first: bool = True
    """RRT* only: stop at the first exact solution (an infinite cost threshold); False: improve
    it until the time or iteration budget ends."""
    inflation: float = 0.15
    """Grow the body (or disc) by this many metres on every side for the validity check; 0: the
    env's own collision geometry. The default leaves room for the tracker's error in the
    corners: 0 gives 5% (level 1) and 35% (level 2) collisions when driven, the env's safety
    radius of 0.3 m leaves corners too narrow for 8% of the level-1 plans within 30 s
    (``docs/RESULTS.md``, planners)."""
    turning_radius: float | None = None
    """Dubins turning radius, m; None: the car's own, ``VehicleConfig.min_turning_radius``."""
    disc_radius: float | None = None
    """``space="r2"``: the robot's radius, m; None: half the car's width."""
    planner_range: float | None = None
    """The tree's longest edge, m (OMPL's ``setRange``); None: OMPL's default (a fifth of the
    space's extent, about 11 m on the 40 m maps). Lyapunov-RRT's step_max is 5; for RRT-Dubins
    5 m was no better here (``docs/RESULTS.md``, planners)."""
    goal_bias: float = 0.05
    """Probability of sampling the goal."""
    resolution: float = 0.05
    """Validity is checked every this many metres along an edge (OMPL takes it as a fraction of
    the space's extent; the conversion is done here)."""
    simplify: bool = True
    """Shorten the found path by greedy shortcuts (:func:`shortcut`); its time counts as
    planning time."""
    simplify_time: float = 0.05
    """Budget of the simplification, s."""
    interpolation_step: float = 0.1
    """Spacing of the returned path states, m."""

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(
                f"PlannerConfig.planner must be one of {', '.join(PLANNERS)}, got {self.planner!r}"
            )
        if self.space not in ("dubins", "r2"):
            raise ValueError(f"PlannerConfig.space must be 'dubins' or 'r2', got {self.space!r}")
        if self.space == "r2" and self.planner == "rrt-dubins":
            raise ValueError("PlannerConfig.space='r2' is for planner='rrt-star' only")
        _positive(self, "time_limit", "resolution", "interpolation_step", "simplify_time")
        _positive(self, "turning_radius", "disc_radius", "planner_range", optional=True)
        if not (math.isfinite(self.inflation) and self.inflation >= 0.0):
            raise ValueError(f"PlannerConfig.inflation must be >= 0 m, got {self.inflation!r}")
        if not (math.isfinite(self.goal_bias) and 0.0 <= self.goal_bias <= 1.0):
            raise ValueError(f"PlannerConfig.goal_bias must be in [0, 1], got {self.goal_bias!r}")
        it = self.max_iterations
        if it is not None and (isinstance(it, bool) or not isinstance(it, int) or it < 1):
            raise ValueError(
                f"PlannerConfig.max_iterations must be None or an int >= 1, got {it!r}"
            )


def _positive(obj: object, *names: str, optional: bool = False) -> None:
    for name in names:
        value = getattr(obj, name)
        if optional and value is None:
            continue
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not (ok and math.isfinite(value) and value > 0):
            raise ValueError(
                f"{type(obj).__name__}.{name} must be a finite number > 0, got {value!r}"
            )


@dataclass(frozen=True)
class PlanResult:
    """One plan. ``states`` is empty unless a path was found (exact or approximate)."""

    status: PlanStatus
    """``"exact"``: a valid path to the goal; ``"approximate"``: the tree's closest approach only;
    ``"timeout"``: nothing within the budget; ``"infeasible"``: the start or goal itself is in
    collision or outside the map (no search was made)."""
    states: NDArray[np.float64]
    """``(M, 3)`` rear-axle (x, y, θ) every ``interpolation_step`` m (``(M, 2)`` for R²)."""
    planning_time: float
    """Wall time of the search and simplification, s (not of setting up or tracking)."""
    tree_size: int
    """Vertices in the planner's tree."""
    path_length: float
    """Length of the returned path, m (NaN without one)."""
    message: str = ""
    """Why a plan is not exact, in words."""
    tree_edges: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2, 2)))
    """``(E, 2, 2)`` the tree's edges as straight (x, y) segments between vertices (filled only
    with ``plan(..., keep_tree=True)``; for plots)."""

    @property
    def solved(self) -> bool:
        """An exact path was found."""
        return self.status == "exact"


def _pose(value: Sequence[float], name: str, dims: int) -> tuple[float, ...]:
    try:
        pose = tuple(float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a sequence of numbers, got {value!r}") from err
    if len(pose) < dims:
        raise ValueError(f"{name} must have at least {dims} values, got {value!r}")
    if not all(math.isfinite(v) for v in pose[:dims]):
        raise ValueError(f"{name} must be finite, got {pose[:dims]}")
    return pose[:dims]


def plan(
    world: PolampMap,
    vehicle: VehicleConfig,
    start: Sequence[float],
    goal: Sequence[float],
    config: PlannerConfig | None = None,
    *,
    keep_tree: bool = False,
) -> PlanResult:
    """Plan from ``start`` to ``goal`` (rear-axle poses (x, y, θ); only (x, y) for R²).

    ``ValueError`` for a non-finite pose; ``"infeasible"`` (with the reason) for a start or goal
    in collision or outside the map. Never blocks longer than ``config.time_limit`` plus the
    simplification budget."""
    cfg = config or PlannerConfig()
    dims = 2 if cfg.space == "r2" else 3
    p0, p1 = _pose(start, "start", dims), _pose(goal, "goal", dims)
    if cfg.space == "r2":
        radius = cfg.disc_radius if cfg.disc_radius is not None else vehicle.width / 2.0
        disc = DiscChecker(world, radius + cfg.inflation)

        def blocked(pose: tuple[float, ...]) -> bool:
            return disc.collides(pose[0], pose[1])

    else:
        car = FootprintChecker(world, vehicle, cfg.inflation)

        def blocked(pose: tuple[float, ...]) -> bool:
            return car.collides(pose[0], pose[1], pose[2])

        p0 = (p0[0], p0[1], math.remainder(p0[2], 2 * math.pi))
        p1 = (p1[0], p1[1], math.remainder(p1[2], 2 * math.pi))
    empty = np.zeros((0, dims))
    for name, pose in (("start", p0), ("goal", p1)):
        if blocked(pose):
            return PlanResult(
                "infeasible",
                empty,
                0.0,
                0,
                math.nan,
                f"the {name} {tuple(round(v, 3) for v in pose)} is in collision or outside "
                f"the map {world.name!r}",
            )

    if cfg.space == "r2":
        return _search_r2(disc, world.bounds, p0, p1, cfg, keep_tree)
    return _search_dubins(car, vehicle, world.bounds, p0, p1, cfg, keep_tree)


class PointChecker(Protocol):
    """What the R² tree asks of an obstacle set: is a disc robot centred at (x, y) in
    collision (or outside the space)?"""

    def collides(self, x: float, y: float) -> bool: ...


def plan_r2(
    checker: PointChecker,
    bounds: tuple[float, float, float, float],
    start: Sequence[float],
    goal: Sequence[float],
    config: PlannerConfig | None = None,
    *,
    keep_tree: bool = False,
) -> PlanResult:
    """RRT* (or RRT) in plain R² on any obstacle set: ``checker.collides(x, y)`` is the disc
    robot's validity (e.g. :class:`~planners.footprint.CircleChecker` for the Goal tasks'
    hazards), ``bounds`` = (x_min, y_min, x_max, y_max) the sampling box. The tree of
    Lyapunov-RRT; the same budget, statuses and rules as :func:`plan` (``config.space`` and
    the car fields are not read)."""
    cfg = config or PlannerConfig(planner="rrt-star", space="r2")
    x_min, y_min, x_max, y_max = (float(b) for b in bounds)
    if not (
        all(math.isfinite(b) for b in (x_min, y_min, x_max, y_max))
        and x_min < x_max
        and y_min < y_max
    ):
        raise ValueError(f"bounds must be finite (x_min, y_min, x_max, y_max), got {bounds!r}")
    p0, p1 = _pose(start, "start", 2), _pose(goal, "goal", 2)
    for name, pose in (("start", p0), ("goal", p1)):
        if checker.collides(pose[0], pose[1]):
            return PlanResult(
                "infeasible",
                np.zeros((0, 2)),
                0.0,
                0,
                math.nan,
                f"the {name} {tuple(round(v, 3) for v in pose)} is in collision or outside "
                "the space",
            )
    return _search_r2(checker, (x_min, y_min, x_max, y_max), p0, p1, cfg, keep_tree)


def _bounds(ob: Any, bounds: tuple[float, float, float, float]) -> Any:
    x_min, y_min, x_max, y_max = bounds
    out = ob.RealVectorBounds(2)
    out.setLow(0, x_min)
    out.setHigh(0, x_max)
    out.setLow(1, y_min)
    out.setHigh(1, y_max)
    return out


def _search_r2(
    checker: PointChecker,
    bounds: tuple[float, float, float, float],
    p0: tuple[float, ...],
    p1: tuple[float, ...],
    cfg: PlannerConfig,
    keep_tree: bool,
) -> PlanResult:
    ob, _, _ = _ompl()
    space = ob.RealVectorStateSpace(2)
    space.setBounds(_bounds(ob, bounds))

    def valid(state: Any) -> bool:
        return not checker.collides(state[0], state[1])

    def to_state(pose: tuple[float, ...]) -> Any:
        s = space.allocState()
        s[0], s[1] = pose[0], pose[1]
        return s

    def read(state: Any) -> tuple[float, ...]:
        return (state[0], state[1])

    return _search(space, valid, to_state, read, p0, p1, cfg, keep_tree)


def _search_dubins(
    car: FootprintChecker,
    vehicle: VehicleConfig,
    bounds: tuple[float, float, float, float],
    p0: tuple[float, ...],
    p1: tuple[float, ...],
    cfg: PlannerConfig,
    keep_tree: bool,
) -> PlanResult:
    ob, _, _ = _ompl()
    radius = cfg.turning_radius or vehicle.min_turning_radius
    space = ob.DubinsStateSpace(radius)
    space.setBounds(_bounds(ob, bounds))

    def valid(state: Any) -> bool:
        return not car.collides(state.getX(), state.getY(), state.getYaw())

    def to_state(pose: tuple[float, ...]) -> Any:
        s = space.allocState()
        s.setX(pose[0])
        s.setY(pose[1])
        s.setYaw(pose[2])
        return s

    def read(state: Any) -> tuple[float, ...]:
        return (state.getX(), state.getY(), state.getYaw())

    return _search(space, valid, to_state, read, p0, p1, cfg, keep_tree)


def _search(
    space: Any,
    valid: Any,
    to_state: Any,
    read: Any,
    p0: tuple[float, ...],
    p1: tuple[float, ...],
    cfg: PlannerConfig,
    keep_tree: bool,
) -> PlanResult:
    """OMPL's search from ``p0`` to ``p1`` on ``space`` (both checked valid by the caller)."""
    ob, og, _ = _ompl()
    empty = np.zeros((0, space.getDimension()))
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(valid)
    si = setup.getSpaceInformation()
    si.setStateValidityCheckingResolution(cfg.resolution / space.getMaximumExtent())
    setup.setStartAndGoalStates(to_state(p0), to_state(p1))
    if cfg.planner == "rrt-dubins":
        planner = og.RRT(si)
    else:
        planner = og.RRTstar(si)
        objective = ob.PathLengthOptimizationObjective(si)
        # an infinite threshold: any solution satisfies it, so RRT* stops at its first one
        objective.setCostThreshold(ob.Cost(math.inf if cfg.stop_at_first else 0.0))
        setup.setOptimizationObjective(objective)
    planner.setGoalBias(cfg.goal_bias)
    if cfg.planner_range is not None:
        planner.setRange(cfg.planner_range)
    setup.setPlanner(planner)
    setup.setup()

    _PLANNED.append(True)
    deadline = time.perf_counter() + cfg.time_limit
    iterations = [0]
    limit = cfg.max_iterations if cfg.planner != "rrt-dubins" else None

    def stop() -> bool:
        iterations[0] += 1
        return time.perf_counter() >= deadline or (limit is not None and iterations[0] > limit)

    t0 = time.perf_counter()
    setup.solve(ob.PlannerTerminationCondition(stop))
    exact = setup.haveExactSolutionPath()
    found = setup.haveSolutionPath()
    vertices = list(setup.getSolutionPath().getStates()) if found else []
    if exact and cfg.simplify:
        vertices = shortcut(si, vertices, time.perf_counter() + cfg.simplify_time)
    planning_time = time.perf_counter() - t0

    data = ob.PlannerData(si)
    setup.getPlannerData(data)
    tree_size = int(data.numVertices())
    edges = _tree_edges(data, read) if keep_tree else np.zeros((0, 2, 2))
    if not found:
        why = "no path within the iteration budget" if limit is not None else "no path"
        return PlanResult(
            "timeout",
            empty,
            planning_time,
            tree_size,
            math.nan,
            f"{why} in {cfg.time_limit:g} s ({tree_size} tree vertices)",
            edges,
        )
    length = float(sum(si.distance(a, b) for a, b in itertools.pairwise(vertices)))
    states = np.array(_interpolate(space, vertices, cfg.interpolation_step, read))
    status: PlanStatus = "exact" if exact else "approximate"
    message = "" if exact else "only an approximate path (the goal was not reached)"
    return PlanResult(status, states, planning_time, tree_size, length, message, edges)


def shortcut(si: Any, vertices: list[Any], deadline: float) -> list[Any]:
    """Greedy shortcuts: from each kept vertex, jump to the farthest later vertex that a valid
    direct edge reaches *and* whose edge is shorter than the path it replaces.

    Used instead of OMPL's ``simplifySolution``, whose B-spline smoothing moves states off the
    Dubins curves: joined again by Dubins curves they can loop (measured: level-1 plans of
    70–120 m for 20 m tasks, which the car cannot drive within the time limit). Stops at
    ``deadline`` (``time.perf_counter()``), keeping the rest of the path as it is."""
    if len(vertices) < 3:
        return vertices
    along = np.concatenate(
        [
            [0.0],
            np.cumsum([si.distance(a, b) for a, b in itertools.pairwise(vertices)]),
        ]
    )
    out, i, n = [vertices[0]], 0, len(vertices)
    while i < n - 1:
        nxt = i + 1
        if time.perf_counter() < deadline:
            for j in range(n - 1, i + 1, -1):
                if si.distance(vertices[i], vertices[j]) < along[j] - along[i] - 1e-9 and (
                    si.checkMotion(vertices[i], vertices[j])
                ):
                    nxt = j
                    break
        out.append(vertices[nxt])
        i = nxt
    return out


def _interpolate(
    space: Any, vertices: list[Any], step: float, read: Any
) -> list[tuple[float, ...]]:
    """States along each edge at most ``step`` apart along the curve (so also as chords),
    both ends included."""
    out = [read(vertices[0])]
    scratch = space.allocState()
    for a, b in itertools.pairwise(vertices):
        n = max(1, math.ceil(space.distance(a, b) / step))
        for i in range(1, n):
            space.interpolate(a, b, i / n, scratch)
            out.append(read(scratch))
        out.append(read(b))
    return out


def _tree_edges(data: Any, read: Any) -> NDArray[np.float64]:
    xy = [read(data.getVertex(i).getState())[:2] for i in range(data.numVertices())]
    segments = [(xy[i], xy[j]) for i in range(len(xy)) for j in data.getEdges(i)]
    return np.array(segments, dtype=np.float64).reshape(-1, 2, 2)
