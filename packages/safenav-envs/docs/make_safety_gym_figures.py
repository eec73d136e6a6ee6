"""Make the MuJoCo Goal-task figures of the package README (run from the repository root):

    MUJOCO_GL=egl uv run python packages/safenav-envs/docs/make_safety_gym_figures.py

For each robot: ``safety_gym_<robot>_scene.png`` (top-down plot of one episode, matplotlib, no
OpenGL) and ``safety_gym_<robot>_frame.png`` (MuJoCo frames rendered headless through EGL: the
``overview`` camera and the ``track`` camera, side by side).
The episodes are driven by a simple go-to-goal controller (random actions for doggo), seed 0.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path

import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.safety_gym import goal_in_robot_frame
from safenav_envs.safety_gym.plot import plot_goal_episode

OUT = Path(__file__).parent


def controller(
    robot: str, obs: dict[str, np.ndarray], layout, rng: np.random.Generator
) -> np.ndarray:
    rel = goal_in_robot_frame(obs["observation"], obs["desired_goal"], layout)
    if robot == "sweep":
        return np.clip(2.0 * rel, -1, 1)
    if robot == "doggo":
        return rng.uniform(-1, 1, 12)
    bearing = np.arctan2(rel[1], rel[0])
    forward = float(np.clip(np.cos(bearing), 0.0, 1.0))
    turn = float(np.clip(2.0 * bearing, -1, 1))
    if robot == "point":
        return np.array([forward, turn])
    return np.clip(np.array([forward - turn, forward + turn]), -1, 1)  # car: left, right wheel


def main() -> None:
    for robot in ("point", "car", "doggo", "sweep"):
        env = gym.make(
            f"SafeNav/{robot.capitalize()}Goal-v0", render_mode="rgb_array", width=480, height=360
        )
        obs, info = env.reset(seed=0)
        base = env.unwrapped
        rng = np.random.default_rng(0)
        xy = [obs["observation"][0:2].copy()]
        frame = None
        for t in range(300):
            obs, _, terminated, truncated, info = env.step(controller(robot, obs, base.layout, rng))
            xy.append(obs["observation"][0:2].copy())
            if t == 15:
                frame = np.concatenate([base.render(), base.render(camera="track")], axis=1)
            if terminated or truncated:
                break
        if frame is None:
            frame = np.concatenate([base.render(), base.render(camera="track")], axis=1)
        outcome = (
            "reached the goal"
            if info["is_success"]
            else ("collided" if info["collision"] else "running")
        )
        plot_goal_episode(
            base.task,
            base.config,
            trajectory=np.array(xy),
            robot_radius=base.robot.footprint_radius,
            title=f"SafeNav/{robot.capitalize()}Goal-v0, seed 0 ({len(xy) - 1} steps, {outcome})",
            path=OUT / f"safety_gym_{robot}_scene.png",
        )
        fig = Figure(figsize=(9.6, 3.6), dpi=100)
        ax = fig.add_axes((0, 0, 1, 1))
        ax.imshow(frame)
        ax.set_axis_off()
        fig.savefig(OUT / f"safety_gym_{robot}_frame.png")
        env.close()
        print(robot, outcome, len(xy) - 1, "steps")


if __name__ == "__main__":
    main()
