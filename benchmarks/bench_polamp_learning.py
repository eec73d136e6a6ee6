"""Learnability check of POLAMP level 1 with an off-the-shelf learner (SB3 SAC + HER), CPU only.

    uv run --group bench python benchmarks/bench_polamp_learning.py --minutes 15 [--tolerance 1.0]

Trains goal-conditioned SAC with SB3's ``HerReplayBuffer`` (future strategy) on
``SafeNav/PolampLevel1-v0`` for a wall-clock budget and evaluates the deterministic policy on the
50 shipped validation tasks every few minutes: success rate (SR), collision rate (CR), mean cost
steps of successful episodes (MTSC). It is a sanity check of the env's defaults (goal tolerance,
observation normalization, step limit), not a result of the paper's method. torch threads: 1.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from _bench import deterministic_episode, sb3_her_sac

import safenav_envs  # noqa: F401
from safenav_envs.polamp.config import PolampConfig, TaskConfig


def evaluate(model, env: gym.Env, tasks: list) -> tuple[float, float, float]:  # type: ignore[type-arg,no-untyped-def]
    succ = coll = 0
    costs = []
    for task in tasks:
        info, cost = deterministic_episode(model, env, task)
        succ += bool(info["is_success"])
        coll += bool(info["collision"])
        if info["is_success"]:
            costs.append(cost)
    n = len(tasks)
    return 100 * succ / n, 100 * coll / n, float(np.mean(costs)) if costs else float("nan")


def car_frame_extractor(env: gym.Env):  # type: ignore[type-arg,no-untyped-def]
    """An SB3 features extractor: the flat dict inputs plus the goal in the car's frame (torch)."""
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    n = sim.config.lidar.n_beams
    scale = torch.as_tensor(1.0 / sim._obs_scale[n : n + 3], dtype=torch.float32)
    offset = torch.as_tensor(sim._obs_offset[n : n + 3], dtype=torch.float32)
    half = float(max(sim.world_half))

    class CarFrameGoal(BaseFeaturesExtractor):  # type: ignore[misc]
        def __init__(self, observation_space: gym.spaces.Dict) -> None:
            dim = sum(int(np.prod(s.shape)) for s in observation_space.spaces.values())
            super().__init__(observation_space, features_dim=dim + 4)

        def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
            s = obs["observation"][:, n : n + 3] * scale + offset
            g = obs["desired_goal"][:, n : n + 3] * scale + offset
            dx, dy = g[:, 0] - s[:, 0], g[:, 1] - s[:, 1]
            c, si = torch.cos(s[:, 2]), torch.sin(s[:, 2])
            dth = g[:, 2] - s[:, 2]
            rel = torch.stack(
                [
                    (c * dx + si * dy) / half,
                    (-si * dx + c * dy) / half,
                    torch.cos(dth),
                    torch.sin(dth),
                ],
                dim=1,
            )
            flat = [obs[k].flatten(1) for k in sorted(obs)]
            return torch.cat([*flat, rel], dim=1)

    return CarFrameGoal


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=15.0)
    parser.add_argument("--eval-every", type=float, default=3.0, help="minutes between evals")
    parser.add_argument("--tolerance", type=float, default=None, help="goal tolerance, m")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--car-frame-goal",
        action="store_true",
        help="the networks also see the goal in the car's frame (computed inside the network, "
        "so HER's relabelled goals stay consistent)",
    )
    args = parser.parse_args()

    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    task_cfg = TaskConfig() if args.tolerance is None else TaskConfig(goal_tolerance=args.tolerance)
    cfg = PolampConfig(task=task_cfg)
    env = gym.make("SafeNav/PolampLevel1-v0", config=cfg)
    eval_env = gym.make("SafeNav/PolampLevel1-v0", config=cfg)
    tasks = eval_env.unwrapped.validation_tasks()  # type: ignore[attr-defined]
    policy_kwargs: dict[str, object] = {"net_arch": [128, 128]}
    if args.car_frame_goal:
        policy_kwargs["features_extractor_class"] = car_frame_extractor(env)
    model = sb3_her_sac(
        env,
        policy_kwargs,
        learning_starts=2000,
        batch_size=256,
        buffer_size=300_000,
        gamma=0.98,
        seed=args.seed,
    )
    start = time.perf_counter()
    print(
        f"goal tolerance {task_cfg.goal_tolerance} m; budget {args.minutes} min; "
        f"car-frame goal feature: {args.car_frame_goal}",
        flush=True,
    )

    class Clock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_eval = args.eval_every * 60

        def _on_step(self) -> bool:
            elapsed = time.perf_counter() - start
            if elapsed >= self.next_eval or elapsed >= args.minutes * 60:
                sr, cr, mtsc = evaluate(self.model, eval_env, tasks)
                print(
                    f"{elapsed / 60:5.1f} min  {self.num_timesteps:7d} steps  "
                    f"SR {sr:5.1f}%  CR {cr:5.1f}%  MTSC {mtsc:5.2f}",
                    flush=True,
                )
                self.next_eval += args.eval_every * 60
            return elapsed < args.minutes * 60

    model.learn(total_timesteps=10_000_000, callback=Clock())


if __name__ == "__main__":
    main()
