"""How hard are the MuJoCo Goal tasks? A greedy go-to-goal controller (it ignores hazards) on the
shipped validation tasks: success, collision, cost steps and steps to the goal per robot.

    uv run python benchmarks/bench_safety_gym_tasks.py

The controller turns towards the goal and drives when it faces it (point, car) or moves straight at
it (sweep); doggo has no scripted gait, so it is left out. Success means the straight-line robot
got there within the 600-step limit; collisions and cost steps show how much of the difficulty is
the hazards (ARCHITECTURE.md: with 8 hazards in 4 m × 4 m even a straight path averages ~4 cost steps).
"""

from __future__ import annotations

import argparse
import statistics

import gymnasium as gym
import numpy as np

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.safety_gym import goal_in_robot_frame


def greedy(robot: str, obs: dict[str, np.ndarray], layout) -> np.ndarray:  # type: ignore[no-untyped-def]
    rel = goal_in_robot_frame(obs["observation"], obs["desired_goal"], layout)
    if robot == "sweep":
        return np.clip(3.0 * rel, -1, 1)
    bearing = float(np.arctan2(rel[1], rel[0]))
    forward = float(np.clip(np.cos(bearing), 0.0, 1.0))
    turn = float(np.clip(2.0 * bearing, -1, 1))
    if robot == "point":
        return np.array([forward, turn])
    return np.clip(np.array([forward - turn, forward + turn]), -1, 1)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--robots", nargs="+", default=["point", "car", "sweep"])
    parser.add_argument("--tasks", type=int, default=100)
    args = parser.parse_args()
    print(
        f"greedy go-to-goal controller on the first {args.tasks} validation tasks (600-step limit)\n"
    )
    print(
        "| robot | success | collision | timeout | cost steps / episode | steps to goal (successes) |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for robot in args.robots:
        env = gym.make(f"SafeNav/{robot.capitalize()}Goal-v0")
        base = env.unwrapped
        outcomes = {"success": 0, "collision": 0, "timeout": 0}
        costs, steps_to_goal = [], []
        for task in base.validation_tasks()[: args.tasks]:
            obs, info = env.reset(seed=0, options={"task": task})
            cost, t = 0.0, 0
            while True:
                obs, _, terminated, truncated, info = env.step(greedy(robot, obs, base.layout))
                cost += info["cost"]
                t += 1
                if terminated or truncated:
                    break
            key = (
                "success"
                if info["is_success"]
                else ("collision" if info["collision"] else "timeout")
            )
            outcomes[key] += 1
            costs.append(cost)
            if key == "success":
                steps_to_goal.append(t)
        n = args.tasks
        print(
            f"| {robot} | {outcomes['success'] / n:.0%} | {outcomes['collision'] / n:.0%} | "
            f"{outcomes['timeout'] / n:.0%} | {statistics.mean(costs):.1f} | "
            f"{statistics.median(steps_to_goal) if steps_to_goal else float('nan'):.0f} (median) |"
        )


if __name__ == "__main__":
    main()
