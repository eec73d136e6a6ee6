"""Are the POLAMP validation tasks solvable with the default rules? A scripted driver says yes.

    uv run python benchmarks/bench_polamp_solvability.py [--tolerance 0.3] [--agile] [--figures DIR]

A pure-pursuit controller (no learning) follows each task's pattern route — start, the pattern's
turn waypoints, goal — through the env's own ``step`` (so collisions, costs and the time limit
apply as for a learner) and the script prints success, collision and cost statistics per level.
It shows that every level-2 task can be driven within the time limit under the default goal
tolerance, and how much harder the paper's 0.3 m tolerance is for a simple controller.
``--figures`` writes one solved episode per level as PNG (the package docs' example pictures).
"""

from __future__ import annotations

import argparse
import math
import statistics
from pathlib import Path

import gymnasium as gym
import matplotlib.image
import numpy as np

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.polamp.config import PolampConfig, TaskConfig, VehicleConfig, agile_config
from safenav_envs.polamp.dataset import PolampTask, level_spec
from safenav_envs.polamp.env import PolampEnv
from safenav_envs.polamp.plot import plot_polamp


def _left(u: np.ndarray) -> np.ndarray:
    return np.array([-u[1], u[0]])


def route(
    task: PolampTask, level: int, radius: float, swing: float, exit_offset: float
) -> np.ndarray:
    """A drivable rear-axle path ``(M, 2)`` through the task's pattern, swinging wide at turns.

    Before a turn the path moves ``swing`` m to the outer side of the street (less when the
    previous turn is close), turns on an arc (``radius`` m, or nearly full lock after a short
    straight) onto a line ``exit_offset`` m to the outer side of the next street, and returns to
    the centre line after the last turn (see ``build_data``'s turn geometry).
    """
    pts = np.array(
        [task.start[:2], *level_spec(level).patterns[task.pattern].waypoints[1:-1], task.goal[:2]]
    )
    out = [pts[0]]
    prev_exit: tuple[np.ndarray, float] | None = None  # (outer normal, offset) after a turn
    for k in range(1, len(pts) - 1):
        a, c, b = pts[k - 1], pts[k], pts[k + 1]
        u_in = (c - a) / np.linalg.norm(c - a)
        u_out = (b - c) / np.linalg.norm(b - c)
        sigma = math.copysign(1.0, u_in[0] * u_out[1] - u_in[1] * u_out[0])  # +1: left turn
        n_in, n_out = -sigma * _left(u_in), -sigma * _left(u_out)  # towards the outer walls
        s_in, r = swing, radius
        if prev_exit is not None and np.linalg.norm(c - a) < 2 * radius + 8.0:
            # short straight since the last turn: keep its lateral offset, turn at nearly full lock
            s_in, r = float(prev_exit[1] * (prev_exit[0] @ n_in)), 5.5
        corner = c + s_in * n_in + exit_offset * n_out  # corner of the two offset lines
        p_in = corner - r * u_in  # arc tangent points (90° turn)
        p_out = corner + r * u_out
        center = p_in + r * sigma * _left(u_in)
        out.append(p_in - 3.0 * u_in)
        phi0 = math.atan2(*(p_in - center)[::-1])
        for t in np.linspace(0.0, sigma * math.pi / 2, 30):
            out.append(center + r * np.array([math.cos(phi0 + t), math.sin(phi0 + t)]))
        out.append(p_out + 1.0 * u_out)
        prev_exit = (n_out, exit_offset)
    if len(pts) > 2:
        out.append(
            pts[-2] + (radius + 8.0) * (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])
        )
    out.append(pts[-1])
    # extend past the goal so the lookahead point never runs out
    out.append(pts[-1] + 5.0 * (pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2]))
    return np.array(out)


def pure_pursuit(
    state: np.ndarray, path: np.ndarray, cfg: PolampConfig, lookahead: float
) -> np.ndarray:
    """Action in [−1, 1]² steering the rear axle towards the path point ``lookahead`` m ahead."""
    veh = cfg.vehicle
    x, y, th, v, g = state
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    # closest point on the path, then walk ``lookahead`` along it
    rel = np.array([x, y]) - path[:-1]
    t = np.clip((rel * seg).sum(axis=1) / seg_len**2, 0.0, 1.0)
    dist = np.linalg.norm(path[:-1] + t[:, None] * seg - np.array([x, y]), axis=1)
    i = int(np.argmin(dist))
    s = t[i] * seg_len[i] + lookahead
    while i < len(seg) - 1 and s > seg_len[i]:
        s -= seg_len[i]
        i += 1
    target = path[i] + min(s, seg_len[i]) / seg_len[i] * seg[i]
    alpha = math.atan2(target[1] - y, target[0] - x) - th
    alpha = math.remainder(alpha, 2 * math.pi)
    steer = math.atan2(2 * veh.wheelbase * math.sin(alpha), lookahead)
    steer = max(-veh.max_steer, min(veh.max_steer, steer))
    v_target = veh.max_speed
    accel = (v_target - v) / veh.dt / veh.max_accel
    rate = (steer - g) / veh.dt / veh.max_steer_rate
    return np.clip(np.array([accel, rate], dtype=np.float32), -1.0, 1.0)


def run_level(level: int, cfg: PolampConfig, args: argparse.Namespace) -> dict[str, object]:
    env = gym.make(f"SafeNav/PolampLevel{level}-v0", config=cfg)
    tasks = env.unwrapped.validation_tasks()  # type: ignore[attr-defined]
    results = []
    for task in tasks:
        env.reset(seed=0, options={"task": task})
        path = route(task, level, args.radius, args.swing, args.exit_offset)
        states, costs, actions = [env.unwrapped.state], 0.0, []  # type: ignore[attr-defined]
        while True:
            action = pure_pursuit(env.unwrapped.state, path, cfg, args.lookahead)  # type: ignore[attr-defined]
            _, _, term, trunc, info = env.step(action)
            actions.append(action)
            states.append(env.unwrapped.state)  # type: ignore[attr-defined]
            costs += info["cost"]
            if term or trunc:
                break
        results.append(
            (info["is_success"], info["collision"], costs, len(states) - 1, task, states, actions)
        )
    return {"results": results, "limit": env.spec.max_episode_steps if env.spec else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tolerance", type=float, default=None, help="goal tolerance, m")
    parser.add_argument("--lookahead", type=float, default=3.5, help="pure pursuit lookahead, m")
    parser.add_argument("--radius", type=float, default=5.8, help="turn arc radius, m")
    parser.add_argument("--swing", type=float, default=0.8, help="outer offset before turns, m")
    parser.add_argument("--exit-offset", type=float, default=0.2, help="outer offset after, m")
    parser.add_argument("--figures", type=Path, default=None, help="write example PNGs here")
    parser.add_argument(
        "--agile",
        action="store_true",
        help="the car of SafeNav/PolampLevel<k>Agile-v0 (45° steering, no reverse)",
    )
    args = parser.parse_args()
    task_cfg = TaskConfig() if args.tolerance is None else TaskConfig(goal_tolerance=args.tolerance)
    vehicle = agile_config().vehicle if args.agile else VehicleConfig()
    cfg = PolampConfig(vehicle=vehicle, task=task_cfg)
    print(
        f"goal tolerance {task_cfg.goal_tolerance} m, heading tolerance {task_cfg.heading_tolerance}, "
        f"max steer {math.degrees(vehicle.max_steer):.0f}°, reverse ≤ {vehicle.max_reverse_speed} m/s, "
        f"turn arc radius {args.radius} m, swing {args.swing} m, exit offset {args.exit_offset} m"
    )
    for level in (1, 2):
        out = run_level(level, cfg, args)
        res = out["results"]
        assert isinstance(res, list)
        n = len(res)
        succ = [r for r in res if r[0]]
        print(
            f"level {level}: SR {100 * len(succ) / n:.0f}%  CR {100 * sum(r[1] for r in res) / n:.0f}%  "
            f"MTSC {statistics.mean([r[2] for r in succ]) if succ else float('nan'):.1f}  "
            f"TTR {statistics.mean([r[3] for r in succ]) if succ else float('nan'):.0f} steps "
            f"(max {max([r[3] for r in succ], default=0)}, limit {out['limit']})  on {n} validation tasks"
        )
        if args.figures is not None and succ:
            args.figures.mkdir(parents=True, exist_ok=True)
            # the solved episode with the longest route
            best = max(succ, key=lambda r: r[4].route_length)
            task, states = best[4], np.array(best[5])
            name = level_spec(level).patterns[task.pattern].name
            path = args.figures / f"polamp_level{level}.png"
            plot_polamp(
                load_world(),
                cfg,
                task=task,
                trajectory=states,
                footprint_every=12,
                title=f"level {level}: {name}\n{best[3]} steps, {best[2]:.0f} cost steps (scripted driver)",
                path=path,
            )
            print(f"  wrote {path}")
            if level == 2:  # one rendered frame (render_mode="rgb_array") in the middle of it
                render_env = PolampEnv(level, config=cfg, render_mode="rgb_array")
                render_env.reset(options={"task": task})
                for action in best[6][:70]:
                    render_env.step(action)
                frame = render_env.render()
                assert frame is not None
                matplotlib.image.imsave(args.figures / "polamp_render.png", frame)
                print(f"  wrote {args.figures / 'polamp_render.png'}")


def load_world():  # type: ignore[no-untyped-def]
    from safenav_envs.polamp.maps import load_builtin_map

    return load_builtin_map("corridors")


if __name__ == "__main__":
    main()
