"""Train Lyapunov-RRT's controller (issue #33): Lyapunov-SAC (or -TD3) on an obstacle-free Goal
robot or POLAMP car, co-learning V and Q_V, with the shared OffPolicyTrainer (HER on the
absolute states) on one torch thread; then save the learner next to its run.

    OMP_NUM_THREADS=1 nice -n 5 uv run python benchmarks/lyapunov_controller.py \
        --env SafeNav/PointGoal-v0 --steps 60000 --out runs/lyapunov/point
    OMP_NUM_THREADS=1 nice -n 5 uv run python benchmarks/lyapunov_controller.py \
        --env SafeNav/PolampLevel1-v0 --steps 40000 --out runs/lyapunov/polamp

A Goal env is the Goal task with ``num_hazards=0`` (``planners.lyapunov.views``), the input the
subgoal-relative view (Δx, Δy in the robot's frame, the robot's own channels, no hazards). A
POLAMP env is its level's world with no obstacles (``obstacle_free_polamp_kwargs``: starts and
goals ``--margin`` m from the walls, the goal within ``--ahead`` degrees of the start heading),
the input Δx, Δy in metres in the car's frame, v and γ (``polamp_view`` with the world's half
extents; no lidar). The family sets the defaults of the distances, the episode limit, ε and
ub (``FAMILY_DEFAULTS``). The Lyapunov actor term
acts from the first actor step (``q_sigma`` None, κ 1: the authors' Safety-Gym settings; their
POLAMP fork's q_sigma 0 never opens under −1-a-step rewards, docs/journal/2026-12-18). Prints
the deterministic controller's success rate on the held-out obstacle-free tasks at each
evaluation, the updates and the wall time; writes ``<out>/controller.{safetensors,json}`` and
``<out>/training.json`` (budget, wall time, evaluations).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from _bench import family_defaults, non_negative_float, positive_float, positive_int

import safenav_envs  # noqa: F401
from planners.lyapunov.learner import LyapunovTD3, LyapunovTD3Config
from planners.lyapunov.networks import LyapunovLossConfig
from planners.lyapunov.sac_learner import LyapunovSAC, LyapunovSACConfig
from planners.lyapunov.views import (
    goal_task_view,
    obstacle_free_goal_task_kwargs,
    obstacle_free_goal_tasks,
    obstacle_free_polamp_kwargs,
    polamp_view,
)
from safe_sac import EnvDims
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig

FAMILY_DEFAULTS = {
    # Goal robots: the monitor's short subgoals (0.3 m goal radius), 300-step episodes, ε the
    # point's travel per step (1 m/s × 0.02 s), ub 5
    "safety-gym": {
        "min_distance": 0.3,
        "max_distance": 1.5,
        "episode_steps": 300,
        "lie_upper": 0.02,
        "upper_bound": 5.0,
    },
    # the POLAMP car: subgoals 1.5–5 m (1 m goal tolerance; the paper's step_max 5 m), 60-step
    # episodes (a −100 crash never beats a −60 timeout, docs/journal/2026-12-18), ε its travel
    # per step (2 m/s × 0.1 s), the authors' POLAMP ub 15
    "polamp": {
        "min_distance": 1.5,
        "max_distance": 5.0,
        "episode_steps": 60,
        "lie_upper": 0.2,
        "upper_bound": 15.0,
    },
}


def _ahead(task: object, degrees: float) -> bool:
    """Whether a POLAMP task's goal lies within ``degrees`` of its start heading."""
    (x, y, heading), (gx, gy, _) = task.start, task.goal  # type: ignore[attr-defined]
    bearing = math.atan2(gy - y, gx - x) - heading
    return abs(math.degrees(math.remainder(bearing, 2 * math.pi))) <= degrees


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="SafeNav/PointGoal-v0", help="a Goal or POLAMP env id")
    parser.add_argument("--steps", type=positive_int, default=60_000, help="env steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=positive_int, default=4)
    parser.add_argument(
        "--episode-steps",
        type=positive_int,
        default=None,
        help="episode limit (default: the family's)",
    )
    parser.add_argument(
        "--algo", choices=("sac", "td3"), default="sac", help="the controller's learner"
    )
    parser.add_argument(
        "--kappa", type=non_negative_float, default=1.0, help="κ of the actor's Lyapunov term"
    )
    parser.add_argument(
        "--lie-upper",
        type=positive_float,
        default=None,
        help="ε of the Lie-derivative term: the largest decrease of V asked per step (about "
        "the robot's travel per step: 1 m/s × 0.02 s for the point, the default on the Goal "
        "robots; the authors' 0.2 makes V saturate at ub within 25 steps of the goal there)",
    )
    parser.add_argument("--upper-bound", type=positive_float, default=None, help="ub of V")
    parser.add_argument("--hidden", type=positive_int, nargs="+", default=[64, 64])
    parser.add_argument("--batch", type=positive_int, default=256)
    parser.add_argument("--learning-starts", type=int, default=2_000)
    parser.add_argument("--noise", type=non_negative_float, default=0.2, help="exploration σ")
    parser.add_argument(
        "--her",
        type=float,
        nargs=3,
        default=[0.2, 0.0, 0.8],
        help="HER fractions (original, random, future): short-range subgoals come from future",
    )
    parser.add_argument(
        "--min-distance", type=positive_float, default=None, help="held-out tasks, m"
    )
    parser.add_argument(
        "--max-distance", type=positive_float, default=None, help="held-out tasks, m"
    )
    parser.add_argument(
        "--margin",
        type=non_negative_float,
        default=12.0,
        help="POLAMP: tasks keep this far from the walls, m",
    )
    parser.add_argument(
        "--goal-tolerance",
        type=positive_float,
        default=None,
        help="POLAMP: the obstacle-free env's success radius, m (default: the env's 1 m; the "
        "paper's 0.3 m makes a subgoal 1 m ahead a target, not an arrival)",
    )
    parser.add_argument(
        "--ahead",
        type=float,
        default=90.0,
        help="POLAMP: keep only tasks whose goal lies within this many degrees of the start "
        "heading (a subgoal on a path lies ahead; one behind a car with a 5.4 m turning radius "
        "needs a manoeuvre)",
    )
    parser.add_argument(
        "--init",
        default=None,
        help="continue training this saved controller (its stem; a fresh replay buffer): the "
        "budget in training.json then adds its own training.json's",
    )
    parser.add_argument("--out", default="runs/lyapunov/point", help="output folder (new)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"--out {str(out)!r} already exists: choose a new folder")

    family = family_defaults(args, FAMILY_DEFAULTS)
    rng = np.random.default_rng(args.seed + 7)
    if family == "polamp":
        kwargs = obstacle_free_polamp_kwargs(
            rng,
            tasks=8 * 2000,
            min_distance=args.min_distance,
            max_distance=args.max_distance,
            margin=args.margin,
            goal_tolerance=args.goal_tolerance,
        )
        for key in ("tasks", "validation_tasks"):
            kwargs[key] = [t for t in kwargs[key] if _ahead(t, args.ahead)]
        kwargs["validation_tasks"] = kwargs["validation_tasks"][:100]
        described: dict[str, object] = {
            "world": "the level's bounds, no obstacles (obstacle_free_polamp_kwargs)",
            "tasks": len(kwargs["tasks"]),
            "margin": args.margin,
            "ahead_degrees": args.ahead,
            "goal_tolerance": args.goal_tolerance,
        }
    else:
        if args.goal_tolerance is not None:
            raise SystemExit(
                "--goal-tolerance is a POLAMP option (the Goal tasks' radius is fixed)"
            )
        kwargs = obstacle_free_goal_task_kwargs()
        described = dict(kwargs)

    def make_env() -> gym.Env:  # type: ignore[type-arg]
        return gym.make(args.env, max_episode_steps=args.episode_steps, **kwargs)

    eval_env = make_env()
    inner = eval_env.unwrapped
    if family == "polamp":
        view = polamp_view(inner.config, inner.sim.world_half)  # type: ignore[attr-defined]
        held_out = kwargs["validation_tasks"]
    else:
        view = goal_task_view(inner.layout)  # type: ignore[attr-defined]
        held_out = obstacle_free_goal_tasks(
            rng,
            100,
            half_extent=inner.config.placement_half_extent,  # type: ignore[attr-defined]
            min_distance=args.min_distance,
            max_distance=args.max_distance,
        )
        # the trainer evaluates on env.unwrapped.validation_tasks(): the short-range set
        inner.validation_tasks = lambda: held_out  # type: ignore[attr-defined]
    goals = np.stack(
        [
            eval_env.reset(seed=10_000 + k, options={"task": t})[0]["desired_goal"]
            for k, t in enumerate(held_out[:64])
        ]
    )
    sink = view.sink(goals)
    lyapunov = LyapunovLossConfig(
        upper_bound=args.upper_bound, lie_upper=args.lie_upper, position_dims=2
    )
    if args.algo == "td3":
        td3 = LyapunovTD3Config(
            view=view,
            hidden_sizes=tuple(args.hidden),
            lyapunov_hidden_sizes=(64, 64),
            batch_size=args.batch,
            exploration_noise=args.noise,
            actor_coefficient=args.kappa,
            q_sigma=None,
            lyapunov=lyapunov,
        )

        def make(dims: EnvDims, seed: int) -> LyapunovTD3 | LyapunovSAC:
            return LyapunovTD3(dims, td3, sink=sink, seed=seed)
    else:
        sac = LyapunovSACConfig(
            view=view,
            hidden_sizes=tuple(args.hidden),
            lyapunov_hidden_sizes=(64, 64),
            batch_size=args.batch,
            learn_alpha=True,
            actor_coefficient=args.kappa,
            lyapunov=lyapunov,
        )

        def make(dims: EnvDims, seed: int) -> LyapunovTD3 | LyapunovSAC:
            return LyapunovSAC(dims, sac, sink=sink, seed=seed)

    if args.init is not None:
        from planners.lyapunov.controllers import load_lyapunov_controller

        initial = load_lyapunov_controller(args.init)
        if type(initial).__name__ != ("LyapunovTD3" if args.algo == "td3" else "LyapunovSAC"):
            raise SystemExit(
                f"--init {args.init!r} is a {type(initial).__name__}, not --algo {args.algo}"
            )

        def make(dims: EnvDims, seed: int) -> LyapunovTD3 | LyapunovSAC:
            return initial  # type: ignore[no-any-return]  (the loaded learner, as it is)

    envs = gym.vector.SyncVectorEnv([make_env for _ in range(args.envs)])
    trainer = OffPolicyTrainer(
        envs,
        make,
        TrainerConfig(
            total_env_steps=args.steps,
            seed=args.seed,
            learning_starts=args.learning_starts,
            warmup_action_hold=5,
            her_fractions=tuple(args.her),
            buffer_capacity=max(args.steps, 1_000),
            max_episode_steps=args.episode_steps,
            log_interval=5_000,
            eval_interval=max(args.steps // 4, 1),
            eval_episodes=50,
            eval_max_tasks=100,
            eval_in_background=False,
            checkpoint_interval=0,
            runs_dir=str(out),
            run_name="train",
            env_name="obstacle_free",
            progress_bar=False,
            tensorboard=False,
        ),
        eval_env=eval_env,
    )
    start = time.perf_counter()
    result = trainer.train()
    wall = time.perf_counter() - start
    with (out / "train" / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    evals = []
    for row in rows:
        evals.append(
            {
                "env_steps": int(row["global_step"]),
                "success_rate": float(row["eval/success_rate"]),
                "collision_rate": float(row["eval/collision_rate"]),
                "ttr": row["eval/ttr"],
            }
        )
        print(
            f"step {row['global_step']}: success_rate {float(row['eval/success_rate']):.2f} "
            f"collision_rate {float(row['eval/collision_rate']):.2f} ttr {row['eval/ttr']}"
        )
    learner = trainer.learner
    assert isinstance(learner, LyapunovTD3 | LyapunovSAC)
    learner.save(out / "controller")
    before = {"env_steps": 0, "updates": 0, "wall_time_s": 0.0}
    if args.init is not None:
        earlier = json.loads((Path(args.init).parent / "training.json").read_text())
        before = {k: earlier[k] for k in before}
    record = {
        "env": args.env,
        "init": args.init,
        "this_run": {"env_steps": args.steps, "updates": result.updates, "wall_time_s": wall},
        "env_kwargs": described,
        "held_out": {"min_distance": args.min_distance, "max_distance": args.max_distance},
        "env_steps": before["env_steps"] + args.steps,
        "updates": before["updates"] + result.updates,
        "wall_time_s": before["wall_time_s"] + wall,
        "seed": args.seed,
        "episode_steps": args.episode_steps,
        "algo": args.algo,
        "kappa": args.kappa,
        "lie_upper": args.lie_upper,
        "upper_bound": args.upper_bound,
        "her_fractions": list(args.her),
        "hidden_sizes": list(args.hidden),
        "evaluations": evals,
    }
    (out / "training.json").write_text(json.dumps(record, indent=1) + "\n")
    print(f"{result.updates} updates, {args.steps} env steps, {wall:.0f} s wall; saved {out}")


if __name__ == "__main__":
    main()
