"""Sample rate and memory of goal-her's HerReplayBuffer next to Stable-Baselines3's HerReplayBuffer.

Both buffers hold the same 500k transitions (episodes of 100 steps, 44-dim states and goals = the
POLAMP state size, 2-dim actions), relabel with HER, and call the same batched reward function.
Repetitions are interleaved; the table shows medians. Run:

    uv run --group bench python benchmarks/bench_goal_her.py

SB3's `sample()` also converts the batch to torch tensors; so the table also shows goal-her's
sample followed by `torch.from_numpy` of every field (what a torch learner does next).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer as SB3HerReplayBuffer

from goal_her import HerReplayBuffer

DIM = 44
ACTION_DIM = 2


def compute_reward(achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
    dist = np.linalg.norm(achieved[..., 39:41] - desired[..., 39:41], axis=-1)
    return np.where(dist <= 0.3, 0.0, -1.0).astype(np.float32)


def compute_terminated(achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
    return np.linalg.norm(achieved[..., 39:41] - desired[..., 39:41], axis=-1) <= 0.3


class TinyGoalEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """Only what SB3's buffer needs: Dict spaces and compute_reward."""

    def __init__(self) -> None:
        box = gym.spaces.Box(-np.inf, np.inf, (DIM,), np.float32)
        self.observation_space = gym.spaces.Dict(
            {"observation": box, "achieved_goal": box, "desired_goal": box}
        )
        self.action_space = gym.spaces.Box(-1, 1, (ACTION_DIM,), np.float32)

    def compute_reward(self, achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
        return compute_reward(achieved, desired, info)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        zero = np.zeros(DIM, np.float32)
        return {"observation": zero, "achieved_goal": zero, "desired_goal": zero}, {}

    def step(self, action: np.ndarray) -> Any:
        raise NotImplementedError("not used by the benchmark")


def fill(
    capacity: int, episode_len: int, rng: np.random.Generator
) -> tuple[HerReplayBuffer, SB3HerReplayBuffer]:
    ours = HerReplayBuffer(
        capacity + capacity // episode_len + 1,
        DIM,
        ACTION_DIM,
        max_episode_steps=episode_len,
        compute_reward=compute_reward,
        compute_terminated=compute_terminated,
    )
    env = DummyVecEnv([TinyGoalEnv])
    sb3 = SB3HerReplayBuffer(
        capacity,
        env.observation_space,
        env.action_space,
        env,
        device="cpu",
        n_sampled_goal=4,
        goal_selection_strategy="future",
    )
    n_episodes = capacity // episode_len
    for _ in range(n_episodes):
        states = rng.normal(size=(episode_len + 1, DIM)).astype(np.float32)
        actions = rng.uniform(-1, 1, size=(episode_len, ACTION_DIM)).astype(np.float32)
        goal = rng.normal(size=DIM).astype(np.float32)
        cost = (rng.random(episode_len) < 0.1).astype(np.float32)
        trunc = np.zeros(episode_len, bool)
        trunc[-1] = True
        ours.add_episode(
            states, actions, -np.ones(episode_len), cost, np.zeros(episode_len, bool), trunc, goal
        )
        for t in range(episode_len):
            o = {
                "observation": states[t : t + 1],
                "achieved_goal": states[t : t + 1],
                "desired_goal": goal[None],
            }
            no = {
                "observation": states[t + 1 : t + 2],
                "achieved_goal": states[t + 1 : t + 2],
                "desired_goal": goal[None],
            }
            sb3.add(
                o,
                no,
                actions[t : t + 1],
                np.array([-1.0]),
                np.array([t == episode_len - 1]),
                [{"TimeLimit.truncated": t == episode_len - 1}],
            )
    return ours, sb3


def sb3_nbytes(buf: SB3HerReplayBuffer) -> int:
    total = 0
    for value in vars(buf).values():
        if isinstance(value, np.ndarray):
            total += value.nbytes
        elif isinstance(value, dict):
            total += sum(v.nbytes for v in value.values() if isinstance(v, np.ndarray))
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--capacity", type=int, default=500_000)
    parser.add_argument("--episode-len", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--iters", type=int, default=50)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    ours, sb3 = fill(args.capacity, args.episode_len, rng)
    print(f"filled both buffers with {len(ours):,} transitions in {time.perf_counter() - t0:.1f} s")

    def ours_sample(batch: int) -> None:
        ours.sample(batch, rng)

    def ours_torch(batch: int) -> None:
        b = ours.sample(batch, rng)
        for field in (
            b.obs,
            b.action,
            b.reward,
            b.cost,
            b.next_obs,
            b.goal,
            b.terminated,
            b.truncated,
        ):
            torch.from_numpy(field)

    def sb3_sample(batch: int) -> None:
        sb3.sample(batch)

    candidates = {
        "goal-her sample": ours_sample,
        "goal-her sample + torch": ours_torch,
        "SB3 HerReplayBuffer.sample": sb3_sample,
    }
    print(
        f"\nsample time per batch (median of {args.repeats} interleaved repeats x {args.iters} calls)"
    )
    print(f"{'buffer':<30}{'batch':>7}{'ms/batch':>11}{'samples/s':>14}{'vs SB3':>9}")
    for batch in (256, 2048):
        times: dict[str, list[float]] = {k: [] for k in candidates}
        for fn in candidates.values():
            fn(batch)  # warm-up
        for _ in range(args.repeats):
            for name, fn in candidates.items():
                start = time.perf_counter()
                for _ in range(args.iters):
                    fn(batch)
                times[name].append((time.perf_counter() - start) / args.iters)
        sb3_ms = statistics.median(times["SB3 HerReplayBuffer.sample"]) * 1e3
        for name in candidates:
            ms = statistics.median(times[name]) * 1e3
            print(f"{name:<30}{batch:>7}{ms:>11.3f}{batch / ms * 1e3:>14,.0f}{sb3_ms / ms:>8.1f}x")

    steps = len(ours)
    episodes = ours.num_episodes
    f32 = 4
    reference = (
        (steps + episodes) * DIM * f32  # T + 1 observations per episode
        + steps * ACTION_DIM * f32  # actions
        + steps * f32 * 2  # reward, cost
        + steps * f32 * 2  # terminated, truncated flags (as float32)
    )
    print("\narray memory")
    print(
        f"  reference (T+1 obs + actions + reward + cost + 2 flags, float32): {reference / 2**20:8.1f} MiB"
    )
    print(
        f"  goal-her HerReplayBuffer.nbytes:                                  {ours.nbytes / 2**20:8.1f} MiB  ({ours.nbytes / reference:.2f}x reference)"
    )
    print(
        f"  SB3 HerReplayBuffer arrays:                                       {sb3_nbytes(sb3) / 2**20:8.1f} MiB  ({sb3_nbytes(sb3) / reference:.2f}x reference)"
    )


if __name__ == "__main__":
    main()
