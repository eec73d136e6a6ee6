"""Does random exploration ever turn the authors' POLAMP car? White vs temporally correlated noise.

    uv run python benchmarks/polamp_exploration.py [--env SafeNav/PolampLevel1Authors-v2] [--episodes 200] [--hold 10]

The car of the authors' level 1 is steered by the steering *rate* (±15°/s, so ±1.5° of wheel
angle per 0.1 s step). The trainer's warm-up actions (``learning_starts``) and SAC's sampling
noise are drawn independently at every step ("white"), so the wheel angle only random-walks.
This script drives ``--episodes`` train tasks of ``--env`` (drawn by its ``reset``) with random
actions of four kinds, all with the spread of U(−1, 1) per component:

* ``white``: U(−1, 1)² at every step (what the trainer's warm-up does);
* ``held``: one U(−1, 1)² action held for ``--hold`` steps, then a new one;
* ``pink`` and ``red``: (1/f)^β Gaussian noise along the episode (β 1 and 2, the generator of
  the trainer's ``--exploration-noise-beta``), scaled to U(−1, 1)'s standard deviation and
  clipped to [−1, 1].

It prints, per kind, the median largest |wheel angle| (°), the median largest heading change from
the start (°), the share of episodes that turn by more than 45° (as far as a turn task asks), the
share that collide, and the mean episode length.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

import safenav_envs  # noqa: F401  (registers the ids)
from safe_sac.noise import powerlaw_noise

UNIFORM_STD = 1.0 / math.sqrt(3.0)
"""Standard deviation of U(−1, 1)."""
TURN_DEG = 45.0


def white(rng: np.random.Generator, steps: int, hold: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (steps, 2))


def held(rng: np.random.Generator, steps: int, hold: int) -> np.ndarray:
    draws = rng.uniform(-1.0, 1.0, (math.ceil(steps / hold), 2))
    return np.repeat(draws, hold, axis=0)[:steps]


def colored(beta: float) -> Callable[[np.random.Generator, int, int], np.ndarray]:
    """(1/f)^β Gaussian noise per component (the trainer's ``exploration_noise_beta`` generator),
    scaled to U(−1, 1)'s standard deviation and clipped to [−1, 1]."""

    def draw(rng: np.random.Generator, steps: int, hold: int) -> np.ndarray:
        noise = powerlaw_noise(beta, (2, steps), rng)
        out: np.ndarray = np.clip(noise.T * UNIFORM_STD, -1.0, 1.0)
        return out

    return draw


KINDS: dict[str, Callable[[np.random.Generator, int, int], np.ndarray]] = {
    "white": white,
    "held": held,
    "pink": colored(1.0),
    "red": colored(2.0),
}


class Steering(NamedTuple):
    """How far one episode steered and turned the car, and how it ended."""

    max_wheel_deg: float
    """Largest |wheel angle|, °."""
    max_turn_deg: float
    """Largest heading change from the start, °."""
    collided: bool
    success: bool
    """Reached the goal (``info["is_success"]`` at the end)."""
    steps: int


def steer_episode(
    env: gym.Env, obs: Any, act: Callable[[int, Any], np.ndarray], limit: int
) -> Steering:
    """Step a POLAMP ``env`` that was just reset (``obs``: its observation) with
    ``act(t, obs)`` until the episode ends, at most ``limit`` steps; the episode's steering."""
    inner = env.unwrapped
    theta0 = float(inner.state[2])  # type: ignore[attr-defined]
    max_wheel = max_turn = 0.0
    hit = success = False
    steps = 0
    for t in range(limit):
        obs, _, term, trunc, info = env.step(act(t, obs))
        steps += 1
        theta, gamma = inner.state[2], inner.state[4]  # type: ignore[attr-defined]
        max_wheel = max(max_wheel, abs(math.degrees(gamma)))
        max_turn = max(max_turn, abs(math.degrees(math.remainder(theta - theta0, 2 * math.pi))))
        hit = hit or bool(info["collision"])
        success = bool(info["is_success"])
        if term or trunc:
            break
    return Steering(max_wheel, max_turn, hit, success, steps)


def explore(env: gym.Env, kind: str, episodes: int, hold: int, seed: int) -> dict[str, float]:
    """Random-action episodes of one noise kind; their steering and turning statistics."""
    rng = np.random.default_rng(seed)
    limit = env.spec.max_episode_steps if env.spec is not None else None
    if limit is None:
        raise ValueError("the env needs a step limit (max_episode_steps)")
    wheel, turned, collided, lengths = [], [], [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        actions = KINDS[kind](rng, limit, hold).astype(np.float32)
        s = steer_episode(env, obs, lambda t, _obs, a=actions: a[t], limit)
        wheel.append(s.max_wheel_deg)
        turned.append(s.max_turn_deg)
        collided.append(s.collided)
        lengths.append(s.steps)
    turned_a = np.array(turned)
    return {
        "median_max_wheel_deg": float(np.median(wheel)),
        "median_max_turn_deg": float(np.median(turned_a)),
        "turn_share": float(np.mean(turned_a > TURN_DEG)),
        "collision_share": float(np.mean(collided)),
        "mean_length": float(np.mean(lengths)),
    }


def describe(kind: str, stats: dict[str, float]) -> str:
    return (
        f"{kind:5s}: largest wheel angle median {stats['median_max_wheel_deg']:5.1f}°, largest "
        f"heading change median {stats['median_max_turn_deg']:5.1f}°, turned > {TURN_DEG:.0f}° in "
        f"{100 * stats['turn_share']:3.0f}% of episodes, collided in "
        f"{100 * stats['collision_share']:3.0f}%, mean length {stats['mean_length']:.0f} steps"
    )


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="SafeNav/PolampLevel1Authors-v2", help="env id")
    parser.add_argument("--episodes", type=int, default=200, help="episodes per noise kind")
    parser.add_argument("--hold", type=int, default=10, help="steps a 'held' action lasts")
    parser.add_argument("--seed", type=int, default=0, help="seed of tasks and noise")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.hold < 1:
        parser.error(f"--hold must be >= 1, got {args.hold}")
    try:
        env = gym.make(args.env)
    except gym.error.Error as err:
        parser.error(f"--env {args.env}: {err}")
    if not hasattr(env.unwrapped, "sim"):
        parser.error(f"--env {args.env} is not a POLAMP env")
    print(f"{args.env}: {args.episodes} random-action episodes per kind, hold {args.hold} steps")
    for kind in KINDS:
        print(describe(kind, explore(env, kind, args.episodes, args.hold, args.seed)))


if __name__ == "__main__":
    main()
