"""Smoke run of Lyapunov-RRT's controller (issue #33): Lyapunov-TD3 on the obstacle-free POLAMP
car (planners.lyapunov.views), trained by the shared OffPolicyTrainer on one torch thread.

The task: start and goal 1.5–5 m apart (a monitor step), uniform headings, success within the
env's 1 m goal tolerance, no heading test. The run's eval.csv holds the deterministic controller's
success rate on the held-out half of the tasks at each evaluation.

    nice -n 10 uv run python benchmarks/learning_lyapunov_polamp.py --steps 30000

Settings: the authors' POLAMP fork where it has them (64 × 64 networks, κ 0.2, q_sigma 0,
ub 15), batch 256, TD3's defaults otherwise; exploration σ 0.2 as pink noise (the fork: OU 0.2).
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from planners.lyapunov.learner import LyapunovTD3, LyapunovTD3Config
from planners.lyapunov.networks import LyapunovLossConfig
from planners.lyapunov.views import obstacle_free_polamp_kwargs, polamp_view
from safe_sac import EnvDims
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig

EPISODE_STEPS = 200


def _ahead(task: object, degrees: float) -> bool:
    (x, y, heading), (gx, gy, _) = task.start, task.goal  # type: ignore[attr-defined]
    bearing = np.arctan2(gy - y, gx - x) - heading
    return bool(abs(np.degrees(np.remainder(bearing + np.pi, 2 * np.pi) - np.pi)) <= degrees)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000, help="env steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--runs-dir", default="runs/lyapunov_polamp")
    parser.add_argument(
        "--episode-steps",
        type=int,
        default=EPISODE_STEPS,
        help="episode limit; below 100 a crash (−100) never beats a timeout (−1 a step)",
    )
    parser.add_argument(
        "--margin", type=float, default=6.0, help="starts and goals keep this far from the walls, m"
    )
    parser.add_argument(
        "--kappa", type=float, default=0.2, help="weight of the Lyapunov term in the actor loss"
    )
    parser.add_argument(
        "--ahead",
        type=float,
        default=None,
        help="keep only tasks whose goal lies within this many degrees of the start heading",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)

    kwargs = obstacle_free_polamp_kwargs(
        np.random.default_rng(args.seed),
        tasks=6000 if args.ahead is not None else 2000,
        margin=args.margin,
    )
    if args.ahead is not None:
        for key in ("tasks", "validation_tasks"):
            kwargs[key] = [t for t in kwargs[key] if _ahead(t, args.ahead)]

    def make_env() -> gym.Env:  # type: ignore[type-arg]
        return gym.make("SafeNav/PolampLevel1-v0", max_episode_steps=args.episode_steps, **kwargs)

    eval_env = make_env()
    inner = eval_env.unwrapped
    view = polamp_view(inner.config)  # type: ignore[attr-defined]
    lidar = np.zeros(inner.config.lidar.n_beams)  # type: ignore[attr-defined]
    goals = np.array(
        [inner.sim.observation_one((*t.goal, 0.0, 0.0), lidar) for t in kwargs["tasks"][:64]]  # type: ignore[attr-defined]
    )
    sink = view.sink(goals)
    config = LyapunovTD3Config(
        view=view,
        hidden_sizes=(64, 64),
        lyapunov_hidden_sizes=(64, 64),
        batch_size=256,
        exploration_noise=0.2,
        actor_coefficient=args.kappa,
        q_sigma=0.0,
        lyapunov=LyapunovLossConfig(upper_bound=15.0, position_dims=2),
    )

    def make(dims: EnvDims, seed: int) -> LyapunovTD3:
        return LyapunovTD3(dims, config, sink=sink, seed=seed)

    envs = gym.vector.SyncVectorEnv([make_env for _ in range(args.envs)])
    run_name = (
        f"seed{args.seed}_{args.steps}_T{args.episode_steps}_m{args.margin:g}_k{args.kappa:g}"
        + ("" if args.ahead is None else f"_ahead{args.ahead:g}")
    )
    trainer = OffPolicyTrainer(
        envs,
        make,
        TrainerConfig(
            total_env_steps=args.steps,
            seed=args.seed,
            learning_starts=2_000,
            warmup_action_hold=10,
            exploration_noise_beta=1.0,
            buffer_capacity=200_000,
            max_episode_steps=args.episode_steps,
            log_interval=2_000,
            eval_interval=max(args.steps // 3, 1),
            eval_episodes=50,
            eval_max_tasks=100,
            eval_in_background=False,
            checkpoint_interval=0,
            runs_dir=args.runs_dir,
            run_name=run_name,
            env_name="polamp_obstacle_free",
            progress_bar=False,
            tensorboard=False,
        ),
        eval_env=eval_env,
    )
    start = time.perf_counter()
    result = trainer.train()
    wall = time.perf_counter() - start
    with (Path(args.runs_dir) / run_name / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        print(
            f"step {row['global_step']}: success_rate {float(row['eval/success_rate']):.2f} "
            f"collision_rate {float(row['eval/collision_rate']):.2f} ttr {row['eval/ttr']}"
        )
    print(f"{result.updates} updates, {args.steps} env steps, {wall:.0f} s wall")


if __name__ == "__main__":
    main()
