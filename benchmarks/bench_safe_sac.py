"""Update throughput of safe-sac's SAC and SAC-Lag next to Stable-Baselines3 SAC, in one run,
plus the trainer's overhead on env stepping.

Sizes (issue #5): 256×256 networks, batch 256, 88-dim goal-conditioned input (44-dim state ‖
44-dim goal, POLAMP's layout), 2-dim actions, fixed α = 0.2 for everyone. One "update" includes
sampling the batch from the algorithm's own replay buffer (goal-her with 20/40/40 HER relabelling
for safe-sac; SB3's plain ReplayBuffer with an 88-dim observation), as in training.
Repetitions of the three are interleaved; medians and the ratio to SB3 are printed.

    uv run python benchmarks/bench_safe_sac.py --threads 1
    uv run python benchmarks/bench_safe_sac.py --threads 2
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from _bench import interleaved_seconds, median_rows

from goal_her import HerReplayBuffer, RelabelFractions
from safe_sac import SAC, EnvDims, SACConfig, SACLag, SACLagConfig, TrainBatch

OBS, GOAL, ACT, BATCH, HIDDEN = 44, 44, 2, 256, (256, 256)


def _reward(achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
    return -(np.linalg.norm(achieved[..., :2] - desired[..., :2], axis=-1) > 0.3).astype(np.float32)


def _terminated(achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
    return np.linalg.norm(achieved[..., :2] - desired[..., :2], axis=-1) <= 0.3


def make_buffer(rng: np.random.Generator, episodes: int = 100, steps: int = 200) -> HerReplayBuffer:
    buf = HerReplayBuffer(
        100_000,
        OBS,
        ACT,
        goal_dim=GOAL,
        max_episode_steps=steps,
        compute_reward=_reward,
        compute_terminated=_terminated,
        relabel=RelabelFractions(0.2, 0.4, 0.4),
    )
    for _ in range(episodes):
        term = np.zeros(steps, bool)
        trunc = np.zeros(steps, bool)
        trunc[-1] = True
        buf.add_episode(
            rng.standard_normal((steps + 1, OBS)).astype(np.float32),
            rng.uniform(-1, 1, (steps, ACT)).astype(np.float32),
            -np.ones(steps, np.float32),
            (rng.random(steps) < 0.1).astype(np.float32),
            term,
            trunc,
            rng.standard_normal(GOAL).astype(np.float32),
        )
    return buf


def safe_sac_runner(cls: type[SAC], config: SACConfig) -> Any:
    learner = cls(EnvDims(OBS, GOAL, ACT), config, seed=0)
    rng = np.random.default_rng(0)
    buf = make_buffer(rng)

    def run(n: int) -> None:
        for _ in range(n):
            learner.update(TrainBatch.from_numpy(buf.sample(BATCH, rng)))

    return run


def sb3_runner() -> Any:
    from stable_baselines3 import SAC as SB3SAC

    class Dummy(gym.Env[np.ndarray, np.ndarray]):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS + GOAL,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (ACT,), np.float32)

        def reset(
            self, *, seed: int | None = None, options: Any = None
        ) -> tuple[np.ndarray, dict[str, Any]]:
            return np.zeros(OBS + GOAL, np.float32), {}

        def step(self, action: np.ndarray) -> Any:
            return np.zeros(OBS + GOAL, np.float32), -1.0, False, False, {}

    model = SB3SAC(
        "MlpPolicy",
        Dummy(),
        batch_size=BATCH,
        buffer_size=100_000,
        learning_starts=0,
        ent_coef=0.2,
        policy_kwargs={"net_arch": list(HIDDEN)},
        device="cpu",
        seed=0,
        verbose=0,
    )
    rng = np.random.default_rng(0)
    rb = model.replay_buffer
    n = 20_000
    rb.observations[:n] = rng.standard_normal((n, 1, OBS + GOAL)).astype(np.float32)
    rb.next_observations[:n] = rng.standard_normal((n, 1, OBS + GOAL)).astype(np.float32)
    rb.actions[:n] = rng.uniform(-1, 1, (n, 1, ACT)).astype(np.float32)
    rb.rewards[:n] = -1.0
    rb.pos = n
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))

    def run(k: int) -> None:
        model.train(gradient_steps=k, batch_size=BATCH)

    return run


def bench_updates(threads: int, reps: int, updates: int) -> None:
    torch.set_num_threads(threads)
    runners = {
        "safe-sac SAC": safe_sac_runner(SAC, SACConfig(hidden_sizes=HIDDEN, batch_size=BATCH)),
        "safe-sac SAC-Lag": safe_sac_runner(
            SACLag, SACLagConfig(hidden_sizes=HIDDEN, batch_size=BATCH)
        ),
        "SB3 SAC": sb3_runner(),
    }
    for run in runners.values():  # warm-up
        run(20)
    calls = {name: functools.partial(run, updates) for name, run in runners.items()}
    seconds = interleaved_seconds(calls, reps)
    rates = {name: [updates / t for t in ts] for name, ts in seconds.items()}
    print(
        f"update throughput, torch threads = {threads}, {reps} interleaved reps × {updates} updates "
        f"(256x256, batch 256, input 88, action 2, incl. buffer sampling)"
    )
    for name, med, lo, hi, ratio in median_rows(rates, "SB3 SAC"):
        print(
            f"  {name:18s} median {med:7.1f} updates/s  (min {lo:6.1f}, max {hi:6.1f})  "
            f"ratio to SB3 {ratio:4.2f}x"
        )


def _env_alone(make_envs: Any, steps: int) -> float:
    envs = make_envs()
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    n = envs.num_envs
    low, high = envs.single_action_space.low, envs.single_action_space.high
    for _ in range(10):
        envs.step(rng.uniform(low, high, (n, len(low))).astype(np.float32))
    t = time.perf_counter()
    for _ in range(steps // n):
        envs.step(rng.uniform(low, high, (n, len(low))).astype(np.float32))
    envs.close()
    return (steps // n) * n / (time.perf_counter() - t)


def _trainer_loop(make_envs: Any, steps: int, *, policy: bool, tmp: str) -> float:
    from safe_sac.trainer import OffPolicyTrainer, TrainerConfig

    cfg = TrainerConfig(
        total_env_steps=steps + 1_000,
        learning_starts=0 if policy else 10**9,
        updates_per_step=0.0,
        buffer_capacity=max(4 * steps, 20_000),
        log_interval=1_000,
        eval_interval=0,
        checkpoint_interval=0,
        runs_dir=tmp,
        progress_bar=False,
        tensorboard=False,
    )
    learner = lambda dims, s: SAC(dims, SACConfig(hidden_sizes=HIDDEN), seed=s)  # noqa: E731
    trainer = OffPolicyTrainer(make_envs(), learner, cfg)
    marks: list[tuple[int, float]] = []
    trainer.train(callback=lambda tr: marks.append((tr.env_steps, time.perf_counter())))
    # time the loop between 1000 steps and the last step (excludes setup and the final checkpoint)
    start = next(m for m in marks if m[0] >= 1_000)
    end = marks[-1]
    return (end[0] - start[0]) / (end[1] - start[1])


def bench_overhead(reps: int, steps: int = 4_000) -> None:
    import tempfile

    envs: dict[str, Any] = {
        "Pendulum-v1 x4 (gymnasium make_vec)": lambda: gym.make_vec("Pendulum-v1", num_envs=4)
    }
    try:
        import safenav_envs  # noqa: F401

        envs["SafeNav/PolampLevel1-v0 x4 (native vector env)"] = lambda: gym.make_vec(
            "SafeNav/PolampLevel1-v0", num_envs=4, vectorization_mode="vector_entry_point"
        )
    except ImportError:
        pass
    torch.set_num_threads(1)
    print(
        f"trainer overhead: env steps/s, {reps} interleaved reps × {steps} steps, updates disabled "
        "(random actions = warm-up phase; policy = actor forward 256x256 per vector step)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in envs.items():
            rates: dict[str, list[float]] = {
                "env alone": [],
                "trainer, random actions": [],
                "trainer, policy actions": [],
            }
            for _ in range(reps):
                rates["env alone"].append(_env_alone(make, steps))
                rates["trainer, random actions"].append(
                    _trainer_loop(make, steps, policy=False, tmp=tmp)
                )
                rates["trainer, policy actions"].append(
                    _trainer_loop(make, steps, policy=True, tmp=tmp)
                )
            base = statistics.median(rates["env alone"])
            print(f"  {name}")
            for key, r in rates.items():
                med = statistics.median(r)
                print(f"    {key:26s} median {med:8.0f} steps/s  ({med / base:4.2f}x of env alone)")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--reps", type=int, default=7)
    parser.add_argument("--updates", type=int, default=100)
    parser.add_argument(
        "--skip-updates", action="store_true", help="only the trainer-overhead part"
    )
    parser.add_argument("--skip-overhead", action="store_true", help="only the update-rate part")
    args = parser.parse_args()
    if not args.skip_updates:
        bench_updates(args.threads, args.reps, args.updates)
    if not args.skip_overhead:
        bench_overhead(max(3, args.reps // 2))


if __name__ == "__main__":
    main()
