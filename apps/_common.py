"""Wiring shared by ``apps/train.py`` and ``apps/eval.py``: name → learner/config, env making,
run-folder metadata, checkpoint resolution, and the pictures (learning curve, trajectory with
subgoals). No algorithm logic lives here: learners come from safe-sac and speis, the loop and
the metrics from safe-sac's trainer and evaluator, the drawings from safenav-envs.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from safenav_core import safe_json

import safenav_envs
from safe_sac import SAC, GoalFrameSpec, SACConfig, SACLag, SACLagConfig
from safe_sac.checkpoint import LOAD_ERRORS, load_checkpoint
from safe_sac.evaluation import ActionScaler, EvalResult, ObsLayout, evaluate
from safe_sac.learner import EnvDims
from safe_sac.runfolder import latest_checkpoint
from safe_sac.trainer import TrainerConfig, TrainingInterrupted
from safenav_envs.registration import registered_ids
from speis import SPEIS, SPEISConfig, family_of_env, get_preset

APP_META = "app.json"
"""Run-folder file written by train.py: env id, CLI algo name, preset, learner config."""
APP_FORMAT = "safenav-app-run"

ALGOS = ("speis", "speis-nosafety", "sac", "sac-lag")
"""CLI algorithm names."""
LEARNERS: dict[str, type[SAC]] = {"speis": SPEIS, "sac": SAC, "sac_lag": SACLag}
"""Learner class by its ``algo`` tag (the checkpoint kind is ``learner/<algo>``)."""
DEFAULT_PRESET = {"safety-gym": "safety-gym/authors-code", "polamp": "polamp/authors-code"}
"""SPEIS preset used when ``--preset`` is not given (see docs/RESULTS.md ## speis)."""


def cli_main(args_class: type[Any], run: Callable[[Any], Any], doc: str | None) -> None:
    """Parse ``args_class`` with tyro and call ``run``; a ``ValueError`` becomes ``error: ...``
    on stderr and exit status 2 (bad options, missing or foreign checkpoints)."""
    import tyro

    args = tyro.cli(args_class, description=doc)
    try:
        run(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from err
    except TrainingInterrupted as stop:  # the first Ctrl-C: a checkpoint was written
        print(f"\n{interrupted_line(stop)}", file=sys.stderr)
        raise SystemExit(130) from None
    except KeyboardInterrupt:  # a second Ctrl-C (or one outside training): stopped at once
        print("\ninterrupted: stopped at once (resume from the last checkpoint)", file=sys.stderr)
        raise SystemExit(130) from None


def interrupted_line(stop: TrainingInterrupted) -> str:
    """The one line a Ctrl-C prints: where training stopped and the exact resume command."""
    command = (
        f"uv run apps/train.py --resume {shlex.quote(str(stop.run_dir))} "
        f"--total-env-steps {stop.total_env_steps}"
    )
    return (
        f"interrupted at env step {stop.env_steps} of {stop.total_env_steps}, checkpoint "
        f"{stop.checkpoint}; resume with: {command}"
    )


def valid_env_ids() -> list[str]:
    """Every registered SafeNav env id (the deprecated ones too, for one release)."""
    return [*registered_ids(), *safenav_envs.deprecated_ids()]


def check_algo(algo: str) -> str:
    if algo not in ALGOS:
        raise ValueError(f"unknown algo {algo!r}; valid: {', '.join(ALGOS)}")
    return algo


def check_env(env_id: str) -> str:
    ids = valid_env_ids()
    if env_id not in ids:
        raise ValueError(f"unknown env {env_id!r}; valid: {', '.join(ids)}")
    return env_id


def episode_limit(env_id: str) -> int:
    return safenav_envs.episode_limit(env_id)


def build_config(
    algo: str,
    env_id: str,
    *,
    preset: str | None,
    overrides: dict[str, Any],
    subgoal_overrides: dict[str, Any],
) -> tuple[type[SAC], SACConfig, str | None]:
    """(learner class, config, preset name) for a CLI algo name on an env.

    ``overrides`` are SACConfig/SACLagConfig/SPEISConfig fields (only those the class has are
    applied; an override the class lacks is an error), ``subgoal_overrides`` SubgoalConfig fields."""
    check_algo(algo)
    horizon = episode_limit(env_id)
    if algo in ("speis", "speis-nosafety"):
        name = preset or DEFAULT_PRESET[family_of_env(env_id)]
        base: SACConfig = get_preset(name).config
        assert isinstance(base, SPEISConfig)
        fields = {"limit_horizon": horizon, "safety": algo == "speis", **overrides}
        sub = dataclasses.replace(base.subgoal, **subgoal_overrides)
        return SPEIS, dataclasses.replace(base, subgoal=sub, **fields), name
    if preset is not None:
        raise ValueError(f"--preset is for speis / speis-nosafety only, got it with algo {algo!r}")
    if algo == "sac-lag":
        return SACLag, SACLagConfig(limit_horizon=horizon, **overrides), None
    sac_fields = {f.name for f in dataclasses.fields(SACConfig)}
    extra = sorted(set(overrides) - sac_fields)
    if extra:
        raise ValueError(f"options {extra} do not apply to algo 'sac'")
    return SAC, SACConfig(**overrides), None


def goal_frame_spec(env_id: str) -> GoalFrameSpec:
    """Where position and heading live in ``env_id``'s state vector, for goal-frame features."""
    env = gym.make(env_id)
    try:
        inner = env.unwrapped
        sim = getattr(inner, "sim", None)
        if sim is not None and hasattr(sim, "goal_in_car_frame"):  # POLAMP: lidar, x, y, θ/π, v, γ
            n = int(sim.config.lidar.n_beams)
            # positions are normalized by size / 2 per axis: y is rescaled to x's unit (a
            # rectangular world) and both to units of 10 m
            width, height = (float(v) for v in sim.world.size)
            return GoalFrameSpec(
                xy=(n, n + 1),
                heading=(n + 2,),
                heading_scale=math.pi,
                offset_scale=width / 2.0 / 10.0,
                relative_heading=True,
                axis_ratio=(1.0, height / width),
            )
        layout = getattr(inner, "layout", None)
        if layout is not None and "xy" in layout.fields:  # Safety-Gym Goal: xy in m, (cos, sin)
            xy = layout["xy"]
            heading = layout.fields.get("heading")
            return GoalFrameSpec(
                xy=(xy.start, xy.start + 1),
                heading=() if heading is None else (heading.start, heading.start + 1),
            )
    finally:
        env.close()
    raise ValueError(
        f"env {env_id!r} does not describe its state layout; --goal-frame is not available"
    )


def learner_from_json(data: dict[str, Any]) -> tuple[type[SAC], SACConfig]:
    """Inverse of the ``learner`` entry of ``app.json``."""
    tag = data.get("algo")
    if not isinstance(tag, str) or tag not in LEARNERS:
        raise ValueError(f"app.json names learner {tag!r}; known: {sorted(LEARNERS)}")
    cls = LEARNERS[tag]
    try:
        return cls, cls.config_class.from_json(safe_json.obj(data.get("config"), "config"))
    except LOAD_ERRORS as err:
        raise ValueError(
            f"app.json field 'learner.config' is malformed ({type(err).__name__}: {err})"
        ) from err
    except ValueError as err:
        raise ValueError(f"app.json field 'learner.config': {err}") from err


def make_vector_env(env_id: str, num_envs: int) -> gym.vector.VectorEnv[Any, Any, Any]:
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")


def scripted_demonstrations(
    env_id: str, episodes: int, speed: float, seed: int, progress_bar: bool = True
) -> tuple[list[Any], int]:
    """``episodes`` successful scripted-driver episodes on train tasks of a POLAMP env
    (``safenav_envs.polamp.driver``) at target ``speed`` m/s, and how many tries failed.

    Tasks are drawn uniformly from the env's train tasks with a generator seeded by ``seed``;
    a failed episode (collision or time limit) is dropped and another task drawn. ``ValueError``
    for a non-POLAMP env, a bad count or speed, or once more tries have failed than were asked
    for and than have succeeded (the speed is too high for the driver)."""
    from tqdm.auto import tqdm  # type: ignore[import-untyped]

    from safenav_envs.polamp.driver import drive_task

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise ValueError(f"--demo-episodes must be an integer >= 0, got {episodes!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"--demo-speed must be a finite number > 0 m/s, got {speed!r}")
    env = gym.make(env_id)
    inner: Any = env.unwrapped
    if not hasattr(inner, "setup") or getattr(inner.setup, "level", None) is None:
        env.close()
        raise ValueError(
            f"--demo-episodes drives the POLAMP scripted driver; {env_id} is not a POLAMP env "
            "of a shipped level (SafeNav/PolampLevel1-v0, SafeNav/PolampLevel1Authors-v2, ...)"
        )
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xDE30]))
    tasks = inner.train_tasks()
    kept: list[Any] = []
    failed = 0
    with tqdm(total=episodes, disable=not progress_bar, desc="demonstrations") as bar:
        while len(kept) < episodes:
            if failed > episodes and failed > len(kept):
                env.close()
                raise ValueError(
                    f"the scripted driver at {speed} m/s failed {failed} of "
                    f"{failed + len(kept)} train tasks of {env_id}: try a lower --demo-speed"
                )
            task = tasks[int(rng.integers(len(tasks)))]
            ep = drive_task(env, task, speed=speed, seed=int(rng.integers(2**31)))
            if ep.success and not ep.collisions.any():
                kept.append(ep)
                bar.update(1)
            else:
                failed += 1
    env.close()
    return kept, failed


def write_app_meta(run_dir: Path, doc: dict[str, Any]) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / APP_META).write_text(json.dumps({"format": APP_FORMAT, **doc}, indent=1))


def read_app_meta(run_dir: Path) -> dict[str, Any]:
    """The run folder's ``app.json``, checked field by field: the env must be a registered
    SafeNav id (a run folder never picks what ``gym.make`` imports), the algo one of
    :data:`ALGOS`, the learner entry one of :data:`LEARNERS`."""
    path = run_dir / APP_META
    if not path.is_file():
        raise ValueError(f"{str(run_dir)!r} is not a SafeNav run folder (no {APP_META})")
    doc = safe_json.load(path)
    where = repr(str(path))
    if not isinstance(doc, dict) or doc.get("format") != APP_FORMAT:
        raise ValueError(f"{where} is not a SafeNav run description")
    env_id = safe_json.field(doc, "env", where)
    if env_id not in valid_env_ids():
        raise ValueError(
            f"{where}: field 'env' is {safe_json.short(env_id)}, not a registered SafeNav env "
            f"id (valid: {', '.join(valid_env_ids())})"
        )
    algo = safe_json.field(doc, "algo", where)
    if algo not in ALGOS:
        raise ValueError(
            f"{where}: field 'algo' is {safe_json.short(algo)}; valid: {', '.join(ALGOS)}"
        )
    safe_json.integer(
        safe_json.field(doc, "num_envs", where), f"{where} field 'num_envs'", lo=1, hi=4096
    )
    learner = safe_json.obj(safe_json.field(doc, "learner", where), f"{where} field 'learner'")
    if not isinstance(learner.get("algo"), str) or learner["algo"] not in LEARNERS:
        raise ValueError(
            f"{where}: field 'learner.algo' is {safe_json.short(learner.get('algo'))}; "
            f"known: {sorted(LEARNERS)}"
        )
    safe_json.obj(safe_json.field(learner, "config", where), f"{where} field 'learner.config'")
    try:
        learner_from_json(learner)
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from err
    overrides = safe_json.obj(
        safe_json.field(doc, "trainer_overrides", where), f"{where} field 'trainer_overrides'"
    )
    try:
        TrainerConfig.from_json(overrides)
    except (TypeError, ValueError, OverflowError) as err:
        raise ValueError(f"{where}: field 'trainer_overrides': {err}") from err
    for key, kinds in (("preset", (str,)), ("command", (str,)), ("demonstrations", (dict,))):
        value = doc.get(key)
        if value is not None and not isinstance(value, kinds):
            raise ValueError(f"{where}: field {key!r} is {safe_json.short(value)}")
    return doc


# ------------------------------------------------------------------ checkpoints
def resolve_checkpoint(path: str | Path) -> tuple[Path | None, Path]:
    """(run folder or None, learner checkpoint stem) for a run folder, a ``step_*`` checkpoint
    folder or a learner stem (``.../learner`` or ``.../learner.json``). A run folder's
    ``latest.json`` may only point at one of its own checkpoints."""
    p = Path(path)
    if p.suffix in (".json", ".safetensors"):
        p = p.with_suffix("")
    if p.is_dir() and (p / "checkpoints" / "latest.json").is_file():
        return p, latest_checkpoint(p / "checkpoints") / "learner"
    if p.is_dir() and (p / "learner.json").is_file():
        stem = p / "learner"
    elif p.with_name(p.name + ".json").is_file():
        stem = p
    elif p.is_dir() and (p / APP_META).is_file():
        raise ValueError(
            f"run folder {str(p)!r} has no checkpoint yet (no checkpoints/latest.json)"
        )
    elif not p.exists() and not p.with_name(p.name + ".json").exists():
        raise ValueError(f"{str(path)!r} does not exist (expected a run folder or a checkpoint)")
    else:
        raise ValueError(
            f"{str(path)!r} is not a run folder or a learner checkpoint "
            "(expected <run>/, <run>/checkpoints/step_*/ or .../learner[.json])"
        )
    run_dir = next((q for q in stem.parents if (q / APP_META).is_file()), None)
    return run_dir, stem


def load_learner(stem: Path) -> SAC:
    """Load a learner of whichever class its checkpoint names (``ValueError`` if foreign)."""
    json_path = stem.with_name(stem.name + ".json")
    try:
        doc = safe_json.load(json_path)
    except ValueError as err:
        raise ValueError(f"{str(json_path)!r} is not a learner checkpoint: {err}") from err
    kind = doc.get("kind", "") if isinstance(doc, dict) else ""
    tag = str(kind).removeprefix("learner/")
    if not str(kind).startswith("learner/") or tag not in LEARNERS:
        raise ValueError(
            f"{str(json_path)!r} is not a learner checkpoint of {sorted(LEARNERS)} (kind {kind!r})"
        )
    load_checkpoint(stem, kind=str(kind))  # checks format, digest and shapes with clear errors
    return LEARNERS[tag].load(stem)


def check_env_matches(learner: SAC, env: gym.Env[Any, Any], env_id: str) -> None:
    layout = ObsLayout.from_space(env.observation_space)
    dims = EnvDims(layout.obs_dim, layout.goal_dim, ActionScaler.from_space(env.action_space).dim)
    if dims != learner.dims:
        raise ValueError(
            f"env/checkpoint mismatch: {env_id} has dims {dataclasses.asdict(dims)}, the checkpoint "
            f"was trained for {dataclasses.asdict(learner.dims)}"
        )


# ------------------------------------------------------------------ evaluation helpers
@dataclasses.dataclass
class TimedPolicy:
    """The learner's policy (deterministic by default), timing every call (per-action inference
    latency). Stochastic actions draw from the learner's own generator."""

    learner: SAC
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
    learner: SAC,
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


def metrics_table(rows: list[tuple[str, EvalResult, float | None]]) -> str:
    """Markdown table: SR / CR (in %), MTSC, TTR, mean cost, episodes, inference ms ("–" where
    it was not measured: train.py's final table; ``apps/eval.py`` measures it)."""
    head = "| run | SR % | CR % | MTSC | TTR | mean cost | episodes | inference ms/action |\n"
    head += "|---|---|---|---|---|---|---|---|\n"
    lines = []
    for name, r, ms in rows:
        lines.append(
            f"| {name} | {100 * r.success_rate:.1f} | {100 * r.collision_rate:.1f} | "
            f"{r.mtsc:.2f} | {r.ttr:.1f} | {r.mean_cost:.2f} | {r.episodes} | "
            f"{'–' if ms is None else f'{ms:.3f}'} |"
        )
    return head + "\n".join(lines) + "\n"


def rollout(
    learner: SAC, env: gym.Env[Any, Any], task: Any, seed: int, deterministic: bool = True
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """One episode on ``task`` (deterministic policy unless told otherwise): states (T+1, d),
    the goal (d,), the last info."""
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)
    obs, info = env.reset(seed=seed, options={"task": task})
    states = [layout.split(obs)[0][0]]
    goal = layout.split(obs)[1][0]
    while True:
        state, g = layout.split(obs)
        action = learner.act(state, g, deterministic=deterministic)[0]
        obs, _, terminated, truncated, info = env.step(scaler.to_env(action))
        states.append(layout.split(obs)[0][0])
        if terminated or truncated:
            break
    return np.stack(states), goal, info


def subgoals_along(
    learner: SAC, states: np.ndarray, goal: np.ndarray, count: int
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
    """Top-down picture of an episode with the predicted subgoals and their spread (POLAMP:
    the paper's Fig. 9 style; Safety-Gym robots: arena, hazards, path)."""
    u: Any = env.unwrapped
    means = scales = None
    if hasattr(u, "sim") and hasattr(u, "world"):  # POLAMP
        from safenav_envs.polamp.plot import plot_polamp

        poses = u.sim.decode_poses(states)
        if subgoals is not None:
            m, b = subgoals
            means = u.sim.decode_poses(m)
            scales = np.abs(u.sim.decode_poses(m + b) - means)[:, :2]
        plot_polamp(
            u.world,
            u.config,
            task=u.task,
            trajectory=poses,
            subgoals=means,
            subgoal_scales=scales,
            title=title,
            path=path,
        )
    elif hasattr(u, "layout") and hasattr(u, "scene"):  # Safety-Gym style robots
        from safenav_envs.safety_gym.plot import plot_goal_episode

        xy = u.layout["xy"]
        if subgoals is not None:
            means, scales = subgoals[0][:, xy], subgoals[1][:, xy]
        plot_goal_episode(
            u.task,
            u.config,
            trajectory=states[:, xy],
            subgoals=means,
            subgoal_scales=scales,
            title=title,
            path=path,
        )
    else:
        raise ValueError(f"no trajectory picture for env {type(u).__name__}")
    return path


def plot_learning_curve(run_dir: Path, path: Path, title: str) -> Path | None:
    """SR / CR / mean cost of the evaluations (eval.csv) and the training success rate
    (progress.csv) against env steps; None if nothing was logged yet."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def read(name: str) -> list[dict[str, str]]:
        f = run_dir / name
        if not f.is_file():
            return []
        try:
            with f.open(newline="") as fh:
                return list(csv.DictReader(fh))
        except (csv.Error, UnicodeDecodeError) as err:
            raise ValueError(f"{str(f)!r} is not a readable CSV log: {err}") from err

    def col(rows: list[dict[str, str]], key: str) -> np.ndarray:
        try:
            return np.array(
                [float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows]
            )
        except (TypeError, ValueError) as err:
            raise ValueError(f"{str(run_dir)!r}: column {key!r} of a CSV log: {err}") from err

    ev, pr = read("eval.csv"), read("progress.csv")
    if not ev and not pr:
        return None
    fig = Figure(figsize=(9, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    if pr:
        ax1.plot(
            col(pr, "global_step"),
            col(pr, "charts/success_rate"),
            color="0.6",
            lw=1,
            label="train SR (episodes)",
        )
    if ev:
        steps = col(ev, "global_step")
        ax1.plot(steps, col(ev, "eval/success_rate"), "o-", label="eval SR")
        ax1.plot(steps, col(ev, "eval/collision_rate"), "s-", label="eval CR")
        ax2.plot(steps, col(ev, "eval/mean_cost"), "o-", color="tab:red", label="eval cost/episode")
        if "eval/mtsc" in ev[0]:
            ax2.plot(steps, col(ev, "eval/mtsc"), "^-", color="tab:purple", label="MTSC")
    ax1.set(xlabel="env steps", ylabel="rate", ylim=(-0.02, 1.02), title=title)
    ax2.set(xlabel="env steps", ylabel="cost steps", title="cost")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path


def env_slug(env_id: str) -> str:
    return env_id.replace("/", "-")


Printer = Callable[[str], None]
