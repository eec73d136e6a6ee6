"""Where do SPEIS' subgoals point, and where do timed-out episodes end? (Safety-Gym Goal tasks)

    uv run python benchmarks/diagnose_subgoals.py <run folder or checkpoint> [--max-tasks N]

The deterministic policy drives one episode per validation task, as the evaluation does. Every
``--every`` steps the subgoal policy's mean μ^H(s_t, g) is read at the visited state, and its
position is compared with the task's hazards: "in a hazard" means closer to a hazard centre
than the hazard radius (where the robot would collide), "in a cost zone" means a clearance of
at most the env's safety margin (where the robot would pay cost). For each episode the script
also records whether the robot stalled, i.e. moved less than ``--stall-distance`` metres in its
last ``--stall-steps`` steps.

At the same read points it also measures how much the critics care about the action there: the
*action gap*, max − min over a 9 × 9 grid of actions in [−0.95, 0.95]² of the actor's critic
objective −Q_r + λ·Q_c (reward heads by min, cost heads by the learner's aggregation, the
learner's current λ; −Q_r alone for SPEIS-noSAFETY); the actor's spread, the mean standard
deviation of its pre-tanh Gaussian; and how far the actor's mean sits from the subgoal prior:
K subgoals s_g^k ~ π^H(·|s, g) give the target actor's Gaussians N(m_k, σ_k) (the prior's
components, K = the learner's ``prior_samples``), and the script reports
min_k ‖(μ − m_k)/σ_k‖ / √dim(A), in standard deviations. A mean between the components of a
two-sided prior (pass a hazard left or right) is far from all of them.

Printed per outcome (success / collision / timeout): episodes, the fraction of subgoal means in
a hazard and in a cost zone, the fraction of episodes that stalled, the mean cost per episode,
the mean action gap, the mean actor std and the actor mean's distance to the nearest prior
component. A subgoal policy that ignores cost shows many
subgoals in hazards; a policy stopped by λ·Q_c in front of them shows stalled timeouts; a small
action gap where it stalls means the critics give the actor almost no gradient there.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis

from safe_sac import aggregate
from safe_sac.evaluation import ActionScaler, ObsLayout
from speis import SPEIS


def main() -> None:
    parser = _diagnosis.parser(__doc__)
    parser.add_argument("--every", type=int, default=10, help="read a subgoal every N steps")
    parser.add_argument("--stall-steps", type=int, default=100)
    parser.add_argument("--stall-distance", type=float, default=0.1, help="metres")
    args = parser.parse_args()
    for name in ("every", "stall_steps"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    _diagnosis.run(args, report)


def _clearance(points: np.ndarray, hazards: np.ndarray, radius: float) -> np.ndarray:
    """Distance from each point (N, 2) to the nearest hazard edge (inf without hazards)."""
    if hazards.size == 0:
        return np.full(len(points), np.inf)
    d = np.linalg.norm(points[:, None, :] - hazards[None, :, :], axis=-1)
    return np.asarray(d.min(axis=1) - radius)


_GRID = torch.linspace(-0.95, 0.95, 9)
_ACTIONS_2D = torch.cartesian_prod(_GRID, _GRID)


def _critic_and_prior(
    learner: SPEIS, state: np.ndarray, goal: np.ndarray, generator: torch.Generator
) -> tuple[float, float, float]:
    """At one state: (max − min of −Q_r + λ·Q_c over the action grid, mean std of the actor,
    distance of the actor's mean to the nearest prior component in its std units)."""
    nets = learner.nets
    a_dim = learner.dims.action_dim
    actions = _ACTIONS_2D if a_dim == 2 else torch.cartesian_prod(*([_GRID[::2]] * a_dim))
    actions = actions.reshape(-1, a_dim).to(learner.device)
    with torch.no_grad():
        x = torch.cat(
            (
                torch.as_tensor(state, device=learner.device),
                torch.as_tensor(goal, device=learner.device),
            ),
            dim=-1,
        )
        mean, log_std = nets.actor.distribution_params(x)
        k = int(learner.config.prior_samples)
        subgoals = learner.subgoal_trainer.policy.sample(
            x[:, : state.shape[1]], x[:, state.shape[1] :], k, generator
        )
        xs = torch.cat((x[:, : state.shape[1]].expand(k, -1), subgoals[:, 0]), dim=-1)
        prior_mean, prior_log_std = learner.target_actor.distribution_params(xs)
        z = (mean - prior_mean) * torch.exp(-prior_log_std)  # (K, a)
        nearest = float(z.norm(dim=-1).min()) / float(np.sqrt(a_dim))
        q = nets.critic(x.expand(len(actions), -1), actions)
        n = nets.reward_heads
        objective = -q[:n].amin(dim=0)
        if nets.cost_heads and learner.config.safety:
            objective = objective + learner.lagrange.value.to(learner.device) * aggregate(
                q[n:], learner.config.cost_aggregation
            )
    return float(objective.max() - objective.min()), float(log_std.exp().mean()), nearest


def report(args: argparse.Namespace) -> None:
    trained = _diagnosis.open_run(args.checkpoint)
    meta, stem, learner, env = trained.meta, trained.stem, trained.learner, trained.env
    if not isinstance(learner, SPEIS):
        raise SystemExit(f"{stem}: not a SPEIS learner ({meta['algo']}): it has no subgoals")
    u: Any = env.unwrapped
    if not (hasattr(u, "layout") and hasattr(u, "task")):
        raise SystemExit(f"{meta['env']}: not a Safety-Gym style Goal task (no hazards to check)")
    xy = u.layout["xy"]  # the position's indices in the state (a slice)
    radius, margin = float(u.config.hazard_radius), float(u.config.safety_margin)
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)
    tasks = list(u.validation_tasks())
    if args.max_tasks is not None:
        tasks = tasks[: args.max_tasks]
    rows: dict[str, list[tuple[float, ...]]] = defaultdict(list)
    generator = torch.Generator(device=learner.device).manual_seed(args.seed)
    for k, task in enumerate(tasks):
        obs, _ = env.reset(seed=args.seed + k, options={"task": task})
        states, sub_means, gaps, stds, nearest, cost, t = [], [], [], [], [], 0.0, 0
        while True:
            state, goal = layout.split(obs)
            if t % args.every == 0:
                with torch.no_grad():
                    s = torch.as_tensor(state, device=learner.device)
                    g = torch.as_tensor(goal, device=learner.device)
                    mean, _ = learner.subgoal_trainer.policy(s, g)
                sub_means.append(mean[0, xy].cpu().numpy())
                gap, std, near = _critic_and_prior(learner, state, goal, generator)
                gaps.append(gap)
                stds.append(std)
                nearest.append(near)
            states.append(state[0, xy])
            action = learner.act(state, goal, deterministic=True)
            obs, _, term, trunc, info = env.step(scaler.to_env(action)[0])
            cost += float(info.get("cost", 0.0))
            t += 1
            if term or trunc:
                break
        states.append(layout.split(obs)[0][0, xy])
        hazards = np.asarray(u.task.hazards, dtype=np.float64).reshape(-1, 2)
        clear = _clearance(np.asarray(sub_means, dtype=np.float64), hazards, radius)
        path = np.asarray(states)
        tail = path[-min(args.stall_steps + 1, len(path)) :]
        stalled = len(path) > args.stall_steps and float(np.linalg.norm(tail[-1] - tail[0])) < (
            args.stall_distance
        )
        outcome = (
            "success"
            if info.get("is_success")
            else ("collision" if info.get("collision") else "timeout")
        )
        rows[outcome].append(
            (
                float(np.mean(clear < 0.0)),
                float(np.mean(clear <= margin)),
                stalled,
                cost,
                float(np.mean(gaps)),
                float(np.mean(stds)),
                float(np.mean(nearest)),
            )
        )
    env.close()
    print(
        f"{stem}\n{meta['env']}, {len(tasks)} validation tasks, deterministic policy; subgoal "
        f"mean read every {args.every} steps; hazard radius {radius:g} m, cost margin {margin:g} m"
    )
    print(
        "\n| outcome | episodes | subgoals in a hazard % | subgoals in a cost zone % | "
        f"stalled (< {args.stall_distance:g} m in the last {args.stall_steps} steps) % | "
        "mean cost | action gap of −Q_r + λ·Q_c | actor std | actor mean to nearest prior "
        "component (std) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for outcome in ("success", "collision", "timeout"):
        r = rows.get(outcome, [])
        if not r:
            print(f"| {outcome} | 0 | – | – | – | – | – | – | – |")
            continue
        a = np.asarray(r, dtype=np.float64)
        print(
            f"| {outcome} | {len(r)} | {100 * a[:, 0].mean():.0f} | {100 * a[:, 1].mean():.0f} | "
            f"{100 * a[:, 2].mean():.0f} | {a[:, 3].mean():.1f} | {a[:, 4].mean():.2f} | "
            f"{a[:, 5].mean():.2f} | {a[:, 6].mean():.2f} |"
        )


if __name__ == "__main__":
    main()
