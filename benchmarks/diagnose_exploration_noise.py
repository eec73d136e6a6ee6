"""Does a trained POLAMP policy's own exploration noise find the turns? White vs pink vs red ε.

    uv run python benchmarks/diagnose_exploration_noise.py <run folder | checkpoint> [--repeats 3]
        [--betas 0 1 2] [--max-tasks N] [--seed 10000]

Drives the run's *stochastic* policy, a = tanh(μ + σ ε) as in training, from every turn task of
the run env's validation set (start and goal headings more than 45° apart), ``--repeats``
episodes per task and per noise colour β. The ε of each episode is one (1/f)^β Gaussian
sequence (``safe_sac.noise``, the trainer's ``--exploration-noise-beta``): β 0 is SAC's white
noise, 1 pink, 2 red. These are the episodes the policy would add to its replay buffer on those
tasks, so the table shows whether a colour makes the policy's data contain turns at all:

* the share of episodes that reach the goal without a collision (what HER can learn a turn
  value from),
* the share whose heading changes by more than 45° from the start,
* the share that collide,
* the median largest |wheel angle|.

The tasks, their reset seeds and the noise RNG (``--seed``) are the same for every colour.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis
from diagnose_polamp_driving import TURN_DEG, turn_degrees
from polamp_exploration import steer_episode

from safe_sac.evaluation import ActionScaler
from safe_sac.noise import EpisodeNoise


def drive(run: _diagnosis.TrainedRun, tasks: list, beta: float, repeats: int, seed: int) -> dict:
    """``repeats`` stochastic episodes per task with (1/f)^β noise; their outcome shares."""
    env = run.env
    scaler = ActionScaler.from_space(env.action_space)
    limit = int(env.spec.max_episode_steps)  # type: ignore[union-attr]
    rng = np.random.default_rng(seed)
    noise = EpisodeNoise(beta, 1, scaler.dim, limit)
    success, turned, collided, wheel = [], [], [], []
    for k, task in enumerate(tasks):
        for _ in range(repeats):
            obs, _ = env.reset(seed=seed + k, options={"task": task})
            noise.restart(np.ones(1, bool))

            def act(t: int, obs: dict[str, np.ndarray]) -> np.ndarray:
                eps = noise.sample(np.array([t]), rng)
                action = run.learner.act(
                    obs["observation"][None], obs["desired_goal"][None], noise=eps
                )[0]
                return scaler.to_env(action)

            s = steer_episode(env, obs, act, limit)
            success.append(s.success and not s.collided)
            turned.append(s.max_turn_deg > TURN_DEG)
            collided.append(s.collided)
            wheel.append(s.max_wheel_deg)
    return {
        "episodes": len(success),
        "success": float(np.mean(success)),
        "turned": float(np.mean(turned)),
        "collided": float(np.mean(collided)),
        "wheel": float(np.median(wheel)),
    }


def report(args: argparse.Namespace) -> None:
    if args.repeats < 1:
        raise SystemExit(f"--repeats must be >= 1, got {args.repeats}")
    bad = [b for b in args.betas if not (math.isfinite(b) and b >= 0.0)]
    if bad:
        raise SystemExit(f"--betas must be finite and >= 0, got {bad[0]}")
    run = _diagnosis.open_run(args.checkpoint)
    inner = run.env.unwrapped
    if not hasattr(inner, "sim") or not hasattr(inner, "validation_tasks"):
        raise SystemExit(f"{run.meta['env']}: not a POLAMP env (no car to drive)")
    turns = [t for t in inner.validation_tasks() if turn_degrees(t.start, t.goal) > TURN_DEG]
    turns = turns[: args.max_tasks] if args.max_tasks else turns
    print(
        f"{run.stem} on {run.meta['env']}: stochastic policy on {len(turns)} validation turn tasks, "
        f"{args.repeats} episodes each per noise colour (seed {args.seed})"
    )
    print(
        "| β | noise | episodes | success | heading change > 45° | collision | median max wheel (°) |"
    )
    print("|---|---|---|---|---|---|---|")
    names = {0.0: "white", 1.0: "pink", 2.0: "red"}
    for beta in args.betas:
        s = drive(run, turns, beta, args.repeats, args.seed)
        print(
            f"| {beta:g} | {names.get(beta, '')} | {s['episodes']} | {100 * s['success']:.0f}% "
            f"| {100 * s['turned']:.0f}% | {100 * s['collided']:.0f}% | {s['wheel']:.1f} |"
        )


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument("--repeats", type=int, default=3, help="episodes per task and noise colour")
    p.add_argument(
        "--betas", type=float, nargs="+", default=[0.0, 1.0, 2.0], help="noise colours β"
    )
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()
