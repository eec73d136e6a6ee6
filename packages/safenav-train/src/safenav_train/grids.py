"""Benchmark grids: methods × envs × settings × seeds at one budget, declared as frozen data.

A :class:`Grid` names the methods it compares (CLI algorithms of
:data:`safenav_train.registry.ALGOS`, or planners of ``apps/plan.py``), the envs, the seeds,
one :class:`Budget` and the :class:`Setting` s (named sets of options; most grids have one).
Each (method, env, setting) is a :class:`Cell`; each (cell, seed) is one trial and one run
folder. A method the grid expects but that is not registered yet (``pending``) is left out with
a note, so CPO or Lyapunov-RRT join a grid by name once they are registered, with no change
here. :data:`GRIDS` holds the shipped grids; :func:`narrow` applies ``--only``.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from safenav_train.registry import ALGOS, check_env

POINT, CAR, DOGGO, SWEEP = (f"SafeNav/{r}Goal-v0" for r in ("Point", "Car", "Doggo", "Sweep"))
LEVEL1, LEVEL2 = "SafeNav/PolampLevel1-v0", "SafeNav/PolampLevel2-v0"


@functools.cache
def planner_names() -> tuple[str, ...]:
    """The planners of ``apps/plan.py`` (the values of ``planners.PlannerConfig.planner``; none
    where the ``planners`` package is not installed). They run on POLAMP envs only."""
    try:
        from planners import PlannerConfig
    except ImportError:
        return ()
    return tuple(typing.get_args(typing.get_type_hints(PlannerConfig)["planner"]))


def is_planner(method: str) -> bool:
    """Whether ``method`` is a planner of ``apps/plan.py`` (not a learner of ``train.py``)."""
    return method not in ALGOS and method in planner_names()


REPO_ROOT = Path(__file__).resolve().parents[4]
"""The workspace checkout this package lives in (``packages/safenav-train/src/safenav_train``)."""

LYAPUNOV_CONTROLLERS: dict[str, str] = {
    POINT: "docs/results/lyapunov/point/controller",
    CAR: "docs/results/lyapunov/car-150k/controller",
    DOGGO: "docs/results/lyapunov/doggo/controller",
    SWEEP: "docs/results/lyapunov/sweep/controller",
    LEVEL1: "docs/results/lyapunov/polamp-tol0.3-120k/controller",
    LEVEL2: "docs/results/lyapunov/polamp-tol0.3-120k/controller",
}
"""Lyapunov-RRT's controller of each env (a checkpoint stem relative to the checkout's root,
with its ROA table ``<stem>_roa``): the committed ones, trained by
``benchmarks/lyapunov_controller.py`` (``docs/RESULTS.md``, planners). A grid runs Lyapunov-RRT
on these envs; one POLAMP controller serves both levels (its view is in metres)."""

LYAPUNOV_INFLATION: dict[str, float] = {DOGGO: 0.0, LEVEL1: 0.8, LEVEL2: 0.8}
"""The tree's inflation (``apps/plan.py --inflation``, m) of a grid's Lyapunov-RRT trial where
it is not the planner's default (0.15 m), as the results document's best rows ran
(``docs/RESULTS.md``, planners): DoggoGoal's 0.3 m disc plus 0.15 m overlaps a hazard at the
start or the goal of 78 of its 100 validation tasks, so it runs with none; on POLAMP 0.8 m keeps
the R² path off the walls that the car's body cuts at corners (and the tree under 1 s)."""

GRID_PLANNER_ENVS: dict[str, tuple[str, ...]] = {"lyapunov-rrt": tuple(LYAPUNOV_CONTROLLERS)}
"""The envs on which a grid can run a planner, where not both POLAMP levels (the RRT planners')."""


def lyapunov_controller(env: str, root: Path = REPO_ROOT) -> Path:
    """The stem of Lyapunov-RRT's controller for ``env`` under ``root``; ``ValueError`` naming
    the env, or the missing file and how to make it."""
    if env not in LYAPUNOV_CONTROLLERS:
        raise ValueError(
            f"Lyapunov-RRT has no controller for {env!r}; valid: {', '.join(LYAPUNOV_CONTROLLERS)}"
        )
    stem = root / LYAPUNOV_CONTROLLERS[env]
    for suffix in (".json", ".safetensors"):
        path = stem.parent / (stem.name + suffix)
        if not path.is_file():
            raise ValueError(
                f"Lyapunov-RRT's controller for {env} is missing: {str(path)!r} (a checkout of "
                "the repository has it; or train one with benchmarks/lyapunov_controller.py)"
            )
    return stem


def planner_inflation(cell_method: str, env: str) -> float | None:
    """The tree inflation a grid's planner trial sets, m (None: the planner's default)."""
    return LYAPUNOV_INFLATION.get(env) if cell_method == "lyapunov-rrt" else None


def planner_envs(method: str) -> tuple[str, ...]:
    """The envs on which a grid runs the planner ``method``."""
    return GRID_PLANNER_ENVS.get(method, (LEVEL1, LEVEL2))


@dataclass(frozen=True)
class Budget:
    """How long each trial runs and how often it evaluates and checkpoints (env steps)."""

    total_env_steps: int
    eval_interval: int
    checkpoint_interval: int
    """A killed trial continues from its last checkpoint: the interval bounds the lost work."""
    learning_starts: int | None = None
    """Warm-up env steps (None: the preset's)."""
    eval_max_tasks: int | None = None
    """Evaluate on the first N validation tasks only (None: all)."""
    num_envs: int | None = None
    """Parallel envs per trial (None: the preset's)."""
    planner_tasks: int | None = None
    """Planners: plan the first N validation tasks (None: all)."""


@dataclass(frozen=True)
class Setting:
    """A named set of options applied to every cell of a grid (per method where they differ)."""

    name: str = "default"
    presets: Mapping[str, str] = field(default_factory=dict)
    """Method name -> ``--preset`` (a speis preset or a recipe; methods without one: theirs)."""
    learner: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Method name -> learner config fields (``subgoal`` takes a mapping of its fields)."""
    trainer: Mapping[str, Any] = field(default_factory=dict)
    """TrainerConfig fields for every learner (the budget's fields are set by the budget)."""
    run: Mapping[str, Any] = field(default_factory=dict)
    """RunOptions fields for every learner (``demo_episodes``, ``variant``, ...)."""


HIGHER_IS_BETTER: dict[str, bool] = {"sr": True, "cr": False, "mtsc": False, "ttr": False}
"""The metrics a :class:`Claim` can compare, and which way is better."""


@dataclass(frozen=True)
class Claim:
    """A claim of the paper that "``ahead`` is ahead of ``behind`` on ``metric``", checked per
    env on the seeds both cells share (a paired comparison)."""

    ahead: str
    behind: str
    metric: str
    source: str = ""
    """Where the paper says it."""


@dataclass(frozen=True)
class Cell:
    """One (method, env, setting) of a grid: one row of its table."""

    method: str
    env: str
    setting: Setting

    @property
    def cell_id(self) -> str:
        """The cell's folder name: ``<env>__<method>[__<setting>]``."""
        tail = "" if self.setting.name == "default" else f"__{self.setting.name}"
        return f"{self.env.replace('/', '-')}__{self.method}{tail}"

    @property
    def is_planner(self) -> bool:
        return is_planner(self.method)


@dataclass(frozen=True)
class Grid:
    """A named benchmark: every (method, env, setting) cell, each over every seed."""

    name: str
    description: str
    methods: tuple[str, ...]
    envs: tuple[str, ...]
    seeds: tuple[int, ...]
    budget: Budget
    settings: tuple[Setting, ...] = (Setting(),)
    pending: tuple[str, ...] = ()
    """Methods the grid expects that may not be registered (or installed: the planners) yet;
    left out, with a note, until they are."""
    paper_table: str | None = None
    """The paper's table these cells fill (a key of :data:`safenav_train.paper.TABLES`)."""
    claims: tuple[Claim, ...] = ()
    """The paper's "A ahead of B" claims, compared on paired seeds in the tables."""

    def available(self) -> tuple[str, ...]:
        """The methods that can run now (pending ones only once registered)."""
        return tuple(m for m in self.methods if m not in self.pending or _known(m))

    def missing_methods(self) -> tuple[str, ...]:
        """Pending methods not registered yet."""
        return tuple(m for m in self.methods if m not in self.available())

    def cells(self) -> list[Cell]:
        """Every runnable cell, in declaration order (planners only on POLAMP envs)."""
        return [
            Cell(m, e, s)
            for e in self.envs
            for m in self.available()
            for s in self.settings
            if not is_planner(m) or e in planner_envs(m)
        ]

    def trials(self) -> list[tuple[Cell, int]]:
        """Every (cell, seed), cell-major."""
        return [(c, s) for c in self.cells() for s in self.seeds]


def _known(method: str) -> bool:
    return method in ALGOS or is_planner(method)


def _learner_fields(method: str) -> set[str]:
    return {f.name for f in dataclasses.fields(ALGOS[method].config_class)}


def check_grid(grid: Grid) -> Grid:
    """``grid`` if it is well formed; ``ValueError`` naming the grid, the field and the value."""
    where = f"grid {grid.name!r}"

    def fail(msg: str) -> ValueError:
        return ValueError(f"{where}: {msg}")

    for name, values in (("methods", grid.methods), ("envs", grid.envs), ("seeds", grid.seeds)):
        if not isinstance(values, tuple) or not values:
            raise fail(f"field {name!r} must be a non-empty tuple, got {values!r:.80}")
        if len(set(values)) != len(values):
            raise fail(f"field {name!r} repeats a value: {values!r:.120}")
    for m in grid.methods:
        if m not in grid.pending and not _known(m):
            raise fail(
                f"field 'methods': unknown method {m!r}; valid: {', '.join([*ALGOS, *planner_names()])} "
                "(or list it in 'pending' until it is registered)"
            )
    for p in grid.pending:
        if p not in grid.methods:
            raise fail(f"field 'pending': {p!r} is not one of the grid's methods")
    for e in grid.envs:
        try:
            check_env(e, flag=f"{where} field 'envs'")
        except ValueError as err:
            raise ValueError(str(err)) from None
    for seed in grid.seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
            raise fail(f"field 'seeds': {seed!r} is not an integer in [0, 2**31)")
    b = grid.budget
    for name in ("total_env_steps", "eval_interval", "checkpoint_interval"):
        value = getattr(b, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < (name[0] == "t"):
            raise fail(f"budget field {name!r} is {value!r}: an integer >= 0 (total: >= 1)")
    for claim in grid.claims:
        for m in (claim.ahead, claim.behind):
            if m not in grid.methods:
                raise fail(f"claim {claim.ahead} > {claim.behind}: {m!r} is not a method")
        if claim.metric not in HIGHER_IS_BETTER:
            raise fail(
                f"claim {claim.ahead} > {claim.behind}: metric {claim.metric!r}; valid: "
                f"{', '.join(HIGHER_IS_BETTER)}"
            )
    names = [s.name for s in grid.settings]
    if not names or len(set(names)) != len(names):
        raise fail(f"field 'settings' needs distinct names, got {names!r}")
    for s in grid.settings:
        for kind, per_method in (("presets", s.presets), ("learner", s.learner)):
            for m in per_method:
                if m not in grid.methods:
                    raise fail(f"setting {s.name!r} field {kind!r}: {m!r} is not a method")
        for m, fields in s.learner.items():
            if m in ALGOS:
                unknown = sorted(set(fields) - _learner_fields(m))
                if unknown:
                    raise fail(
                        f"setting {s.name!r} field 'learner' of {m!r}: no such config field "
                        f"{', '.join(map(repr, unknown))} in {ALGOS[m].config_class.__name__}"
                    )
    return grid


_GYM_BUDGET = Budget(total_env_steps=500_000, eval_interval=10_000, checkpoint_interval=25_000)
_PAPER_SEEDS = (0, 1, 2)
_ABLATION = Setting(
    "paper-ablation",
    presets={"speis": "safety-gym/paper", "speis-nosafety": "safety-gym/paper"},
    learner={  # the paper's ablation: H = 0.2 fixed, d = 3, λ0 = 0.5, α = 0.5 (the preset's)
        "sac": {"alpha": 0.2, "learn_alpha": False},
        "sac-lag": {"alpha": 0.2, "learn_alpha": False, "cost_limit": 3.0, "lambda_init": 0.5},
    },
)

_FRONTIER_BUDGETS = (1.0, 3.0, 10.0)
_FRONTIER_PID = {"lambda_rule": "pid", "lambda_pid": (0.1, 0.02, 0.0)}
"""The PID rule's gains and epoch of the first #30 measurement (docs/journal/2026-12-24-cost-limit-30.md)."""


def _frontier_settings() -> tuple[Setting, ...]:
    """d ∈ {1, 3, 10} with the presets' λ rule, then the same with the PID rule."""
    plain = tuple(
        Setting(f"d{d:g}", learner={m: {"cost_limit": d} for m in ("speis", "sac-lag")})
        for d in _FRONTIER_BUDGETS
    )
    pid = tuple(
        Setting(
            f"d{d:g}-pid",
            learner={m: {"cost_limit": d, **_FRONTIER_PID} for m in ("speis", "sac-lag")},
            trainer={"epoch_env_steps": 2_000},
        )
        for d in _FRONTIER_BUDGETS
    )
    return plain + pid


COST_FRONTIER = Grid(
    "cost-frontier",
    "The cost–return frontier (#30): SPEIS and SAC-Lag on SweepGoal and PointGoal at the budgets "
    "d = 1, 3 and 10, with the presets' λ rule (settings d1, d3, d10) and with the PID rule "
    "(d1-pid, d3-pid, d10-pid); the embedded default's budget of 70k env steps. "
    "`benchmarks/plot_frontier.py` draws the final mean episode cost and SR against d.",
    methods=("speis", "sac-lag"),
    envs=(SWEEP, POINT),
    seeds=(0, 1),
    budget=Budget(total_env_steps=70_000, eval_interval=10_000, checkpoint_interval=10_000),
    settings=_frontier_settings(),
)


PAPER_SAFETY_GYM = Grid(
    "paper-safety-gym",
    "The paper's Safety Gym table: point, car, doggo and sweep; SPEIS, SPEIS-noSAFETY, "
    "SAC-Lag, SAC, CPO, Lyapunov-RRT (every robot: grids.LYAPUNOV_CONTROLLERS); each "
    "with its preset.",
    methods=("speis", "speis-nosafety", "sac-lag", "sac", "cpo", "lyapunov-rrt"),
    pending=("lyapunov-rrt",),  # needs planners
    envs=(POINT, CAR, DOGGO, SWEEP),
    seeds=_PAPER_SEEDS,
    budget=_GYM_BUDGET,
    paper_table="safety-gym",
    claims=(
        Claim("speis", "sac-lag", "sr", "SPEIS ... one of the highest success rates"),
        Claim("speis", "speis-nosafety", "cr", "SPEIS has the lowest collision rate"),
        Claim("speis", "sac", "cr", "SPEIS has the lowest collision rate"),
    ),
)

GRIDS: dict[str, Grid] = {
    g.name: check_grid(g)
    for g in (
        Grid(
            "smoke",
            "Four tiny trials (SPEIS and SAC-Lag on SweepGoal, seeds 0 and 1): the app end to end in "
            "minutes; the numbers mean nothing at this budget.",
            methods=("speis", "sac-lag"),
            envs=(SWEEP,),
            seeds=(0, 1),
            budget=Budget(1_200, 600, 400, learning_starts=400, eval_max_tasks=5, num_envs=2),
            paper_table="safety-gym",
            claims=(Claim("speis", "sac-lag", "sr", "not the paper: exercises the comparison"),),
        ),
        PAPER_SAFETY_GYM,
        COST_FRONTIER,
        dataclasses.replace(
            PAPER_SAFETY_GYM,
            name="paper-polamp",
            description="The paper's POLAMP tables: levels 1 and 2; SPEIS, SAC-Lag, SAC, "
            "SAC-NCMP, RRT-Dubins, Lyapunov-RRT.",
            methods=("speis", "sac-ncmp", "sac-lag", "sac", "rrt-dubins", "lyapunov-rrt"),
            pending=("rrt-dubins", "lyapunov-rrt"),  # rrt-dubins: needs planners
            envs=(LEVEL1, LEVEL2),
            budget=dataclasses.replace(_GYM_BUDGET, learning_starts=20_000),
            paper_table="polamp",
            claims=(Claim("speis", "sac-lag", "sr", "level 2: SAC-LAG ... zero performance"),),
        ),
        Grid(
            "ablation",
            "The paper's ablation (its Fig. 'ablation study'): SAC, SAC-Lag, SPEIS-noSAFETY and "
            "SPEIS on PointGoal with the paper's values (SAC entropy weight 0.2 fixed, d = 3, "
            "λ0 = 0.5, SPEIS α = 0.5).",
            methods=("speis", "speis-nosafety", "sac-lag", "sac"),
            envs=(POINT,),
            seeds=_PAPER_SEEDS,
            budget=_GYM_BUDGET,
            settings=(_ABLATION,),
            paper_table="safety-gym",
            claims=(
                Claim("speis-nosafety", "sac", "sr", "subgoals increase the success rate"),
                Claim("speis", "speis-nosafety", "cr", "safety constraints reduce collisions"),
                Claim("sac-lag", "sac", "cr", "safety constraints reduce collisions"),
            ),
        ),
    )
}
"""Every shipped grid by name."""


def get_grid(name: str) -> Grid:
    """The shipped grid called ``name``; ``ValueError`` listing them otherwise."""
    if name not in GRIDS:
        raise ValueError(f"unknown grid {name!r}; valid: {', '.join(GRIDS)}")
    return GRIDS[name]


def parse_only(terms: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """``["algo=speis", "env=SafeNav/PointGoal-v0", "seeds=0,1"]`` as {key: values};
    ``ValueError`` naming a malformed term or an unknown key."""
    keys = {"algo": "algo", "method": "algo", "env": "env", "seeds": "seeds", "seed": "seeds"}
    keys["setting"] = "setting"
    out: dict[str, tuple[str, ...]] = {}
    for term in terms:
        key, sep, value = term.partition("=")
        if not sep or not value or key not in keys:
            raise ValueError(
                f"--only {term!r}: expected KEY=VALUE[,VALUE...] with KEY one of "
                "algo, env, seeds, setting"
            )
        out[keys[key]] = tuple(v.strip() for v in value.split(",") if v.strip())
    return out


def steps_label(steps: int) -> str:
    """``steps`` as the budgets are written: 1200, 50k, 1.5M."""
    if steps >= 1_000_000 and steps % 100_000 == 0:
        return f"{steps / 1_000_000:g}M"
    if steps >= 1_000 and steps % 1_000 == 0:
        return f"{steps // 1_000}k"
    return str(steps)


def at_budget(grid: Grid, total_env_steps: int) -> Grid:
    """``grid`` with every learner trial run for ``total_env_steps`` env steps instead of the
    grid's own budget (``apps/benchmark.py --total-env-steps``: a machine that cannot run the
    full budget). Named ``<grid>-<steps>`` (``paper-safety-gym-50k``), so its run folders never
    mix with those of another budget; the eval and checkpoint intervals are capped at the new
    total. Planner trials are unchanged."""
    if isinstance(total_env_steps, bool) or not isinstance(total_env_steps, int):
        raise ValueError(f"--total-env-steps must be an int >= 1, got {total_env_steps!r}")
    if total_env_steps < 1:
        raise ValueError(f"--total-env-steps must be >= 1, got {total_env_steps}")
    b = grid.budget
    budget = dataclasses.replace(
        b,
        total_env_steps=total_env_steps,
        eval_interval=min(b.eval_interval, total_env_steps),
        checkpoint_interval=min(b.checkpoint_interval, total_env_steps),
    )
    name = f"{grid.name}-{steps_label(total_env_steps)}"
    return check_grid(dataclasses.replace(grid, name=name, budget=budget))


def narrow(grid: Grid, terms: Sequence[str]) -> Grid:
    """``grid`` restricted to the ``--only`` terms; every named value must be in the grid."""
    only = parse_only(terms)
    methods, envs, settings = grid.methods, grid.envs, grid.settings
    seeds: tuple[int, ...] = grid.seeds
    if "algo" in only:
        for m in only["algo"]:
            if m not in grid.available():
                why = " (pending: not registered yet)" if m in grid.methods else ""
                raise ValueError(
                    f"--only algo={m}: not a method of grid {grid.name!r}{why}; "
                    f"valid: {', '.join(grid.available())}"
                )
        methods = tuple(m for m in methods if m in only["algo"])
    if "env" in only:
        for e in only["env"]:
            if e not in grid.envs:
                raise ValueError(
                    f"--only env={e}: not an env of grid {grid.name!r}; valid: {', '.join(envs)}"
                )
        envs = tuple(e for e in envs if e in only["env"])
    if "seeds" in only:
        try:
            wanted = tuple(int(s) for s in only["seeds"])
        except ValueError:
            raise ValueError(f"--only seeds={','.join(only['seeds'])}: not integers") from None
        seeds = wanted
    if "setting" in only:
        names = [s.name for s in grid.settings]
        for n in only["setting"]:
            if n not in names:
                raise ValueError(f"--only setting={n}: valid: {', '.join(names)}")
        settings = tuple(s for s in settings if s.name in only["setting"])
    narrowed = dataclasses.replace(
        grid,
        methods=methods,
        envs=envs,
        seeds=seeds,
        settings=settings,
        pending=tuple(p for p in grid.pending if p in methods),
        claims=tuple(c for c in grid.claims if {c.ahead, c.behind} <= set(methods)),
    )
    return check_grid(narrowed)
