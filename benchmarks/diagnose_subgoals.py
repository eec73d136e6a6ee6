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

For 2-D actions it also tests that two-sided prior directly. The prior's density before the
tanh squashing, mean_k N(u; m_k, σ_k) (a squashed wide Gaussian alone piles up at ±1 and would
look two-sided), is evaluated at u = atanh a on a 21 × 21 grid of actions a in [−0.95, 0.95]²:
*prior modes* counts the grid points that are local maxima over their 8 neighbours and hold at
least 10% of the grid's largest density (1 = one-sided, ≥ 2 = the prior offers several ways),
and *prior density at the actor's action* is the prior's density at tanh μ relative to its
largest value on the grid (1: the actor picked a prior mode; near 0: it sits in a trough of
the prior, between its modes or away from all of them).

Which of the actor loss' two terms holds the actor there: the *KL pull* is the norm of the
gradient of α·(log π − log π_prior) with respect to the pre-tanh action at the actor's mean (its
std held), the *critic pull* that of −Q_r + λ·Q_c(tanh u). Their ratio, median over an
episode's read points, is ≪ 1 where the critics alone decide the action, so that a better prior
could not move it (an entropy floor's β·log π term is not included).

Printed per outcome (success / collision / timeout): episodes, the fraction of subgoal means in
a hazard and in a cost zone, the fraction of episodes that stalled, the mean cost per episode,
the mean action gap, the mean actor std, the actor mean's distance to the nearest prior
component, the fraction of read points with a multi-modal prior, the mean relative prior
density at the actor's action and the KL pull / critic pull ratio. A subgoal policy that ignores cost shows many
subgoals in hazards; a policy stopped by λ·Q_c in front of them shows stalled timeouts; a small
action gap where it stalls means the critics give the actor almost no gradient there.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis

from safe_sac import aggregate, squashed_log_prob
from safe_sac.evaluation import ActionScaler, ObsLayout
from speis import SPEIS, subgoal_prior_log_prob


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
_FINE = torch.linspace(-0.95, 0.95, 21)
_MODE_FLOOR = 0.1  # a local maximum counts as a mode from this fraction of the largest density


def _prior_modes(
    prior_mean: torch.Tensor, prior_log_std: torch.Tensor, actor_mean: torch.Tensor
) -> tuple[float, float]:
    """(number of modes of the 2-D prior's pre-tanh density on the 21 × 21 action grid, that
    density at the actor's mean relative to the grid's largest); NaN, NaN for other action dims.

    ``prior_mean``, ``prior_log_std``: the K pre-tanh Gaussians (K, 2) of the prior's
    components; ``actor_mean``: the actor's pre-tanh mean (2,)."""
    if prior_mean.shape[-1] != 2:
        return float("nan"), float("nan")
    grid = torch.cartesian_prod(_FINE, _FINE).to(prior_mean)  # (G, 2), row-major over (a0, a1)
    star = torch.tanh(actor_mean).clamp(-0.999, 0.999).reshape(1, 2)
    actions = torch.cat((grid, star))
    u = torch.atanh(actions)[None]  # (1, G + 1, 2)
    noise = (u - prior_mean[:, None]) * torch.exp(-prior_log_std[:, None])
    # pre-tanh density: one wide squashed Gaussian piles up at ±1 and would count as two modes
    log_p = torch.logsumexp(
        (-0.5 * noise.square() - prior_log_std[:, None]).sum(dim=-1), dim=0
    )  # (G + 1,), up to a constant
    dens = log_p[:-1].reshape(1, 1, len(_FINE), len(_FINE))
    pooled = torch.nn.functional.max_pool2d(dens, 3, stride=1, padding=1)
    top = dens.max()
    modes = (dens >= pooled) & (dens >= top + float(np.log(_MODE_FLOOR)))
    return float(modes.sum()), float(torch.exp(log_p[-1] - torch.maximum(top, log_p[-1])))


class ReadPoint(NamedTuple):
    """What :func:`_critic_and_prior` measures at one visited state."""

    gap: float
    """max − min of −Q_r + λ·Q_c over the action grid."""
    std: float
    """Mean std of the actor's pre-tanh Gaussian."""
    nearest: float
    """Distance of the actor's mean to the nearest prior component, in that component's std."""
    modes: float
    """:func:`_prior_modes`' number of prior modes (NaN unless 2-D actions)."""
    density: float
    """:func:`_prior_modes`' relative prior density at the actor's mean (NaN unless 2-D)."""
    kl_pull: float
    """‖∂/∂u α·(log π(u) − log π_prior(u))‖ at u = the actor's mean (π's std held)."""
    critic_pull: float
    """‖∂/∂u (−Q_r + λ·Q_c)(tanh u)‖ at u = the actor's mean."""


def _objective(learner: SPEIS, x: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The actor's critic objective −min_j Q_r_j + λ·agg_j Q_c_j at ``actions`` (−Q_r alone
    without safety), one value per action."""
    nets = learner.nets
    q = nets.critic(x.expand(len(actions), -1), actions)
    n = nets.reward_heads
    objective = -q[:n].amin(dim=0)
    if nets.cost_heads and learner.config.safety:
        lam = learner.constraint.value.to(learner.device)
        objective = objective + lam * aggregate(q[n:], learner.config.cost_aggregation)
    return objective


def _critic_and_prior(
    learner: SPEIS, state: np.ndarray, goal: np.ndarray, generator: torch.Generator
) -> ReadPoint:
    """The critics' and the prior's hold on the actor at one state (see :class:`ReadPoint`)."""
    nets = learner.nets
    a_dim = learner.dims.action_dim
    actions = _ACTIONS_2D if a_dim == 2 else torch.cartesian_prod(*([_GRID[::2]] * a_dim))
    actions = actions.reshape(-1, a_dim).to(learner.device)
    d = state.shape[1]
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
        subgoals = learner.subgoal_trainer.policy.sample(x[:, :d], x[:, d:], k, generator)
        xs = torch.cat((x[:, :d].expand(k, -1), subgoals[:, 0]), dim=-1)
        prior_mean, prior_log_std = learner.target_actor.distribution_params(xs)
        z = (mean - prior_mean) * torch.exp(-prior_log_std)  # (K, a)
        nearest = float(z.norm(dim=-1).min()) / float(np.sqrt(a_dim))
        modes, density = _prior_modes(prior_mean, prior_log_std, mean[0])
        objective = _objective(learner, x, actions)
    # the two terms of the actor loss as functions of the (deterministic) pre-tanh action
    u = mean.clone().requires_grad_(True)
    with torch.enable_grad():
        log_pi = squashed_log_prob(u, (u - mean) * torch.exp(-log_std), log_std)
        log_prior = subgoal_prior_log_prob(learner.target_actor, x[:, :d], u, subgoals)
        kl = float(learner.config.alpha) * (log_pi - log_prior).sum()
        (kl_grad,) = torch.autograd.grad(kl, u)
        (critic_grad,) = torch.autograd.grad(_objective(learner, x, torch.tanh(u)).sum(), u)
    return ReadPoint(
        gap=float(objective.max() - objective.min()),
        std=float(log_std.exp().mean()),
        nearest=nearest,
        modes=modes,
        density=density,
        kl_pull=float(kl_grad.norm()),
        critic_pull=float(critic_grad.norm()),
    )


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
        states, sub_means, reads, cost, t = [], [], [], 0.0, 0
        while True:
            state, goal = layout.split(obs)
            if t % args.every == 0:
                with torch.no_grad():
                    s = torch.as_tensor(state, device=learner.device)
                    g = torch.as_tensor(goal, device=learner.device)
                    mean, _ = learner.subgoal_trainer.policy(s, g)
                sub_means.append(mean[0, xy].cpu().numpy())
                reads.append(_critic_and_prior(learner, state, goal, generator))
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
        gap, std, nearest, modes, density, kl_pull, critic_pull = np.asarray(
            reads, dtype=np.float64
        ).T
        rows[outcome].append(
            (
                float(np.mean(clear < 0.0)),
                float(np.mean(clear <= margin)),
                stalled,
                cost,
                float(np.mean(gap)),
                float(np.mean(std)),
                float(np.mean(nearest)),
                float(np.mean(modes >= 2)) if np.isfinite(modes).all() else float("nan"),
                float(np.mean(density)),
                float(np.median(kl_pull / np.maximum(critic_pull, 1e-12))),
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
        "component (std) | multi-modal prior % | prior density at the actor's action | "
        "KL pull / critic pull (median) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for outcome in ("success", "collision", "timeout"):
        r = rows.get(outcome, [])
        if not r:
            print(f"| {outcome} | 0 |" + " – |" * 10)
            continue
        a = np.asarray(r, dtype=np.float64)
        print(
            f"| {outcome} | {len(r)} | {100 * a[:, 0].mean():.0f} | {100 * a[:, 1].mean():.0f} | "
            f"{100 * a[:, 2].mean():.0f} | {a[:, 3].mean():.1f} | {a[:, 4].mean():.2f} | "
            f"{a[:, 5].mean():.2f} | {a[:, 6].mean():.2f} | {_pct(a[:, 7])} | "
            f"{_num(a[:, 8])} | {a[:, 9].mean():.3f} |"
        )


def _pct(values: np.ndarray) -> str:
    return "–" if np.isnan(values).any() else f"{100 * values.mean():.0f}"


def _num(values: np.ndarray) -> str:
    return "–" if np.isnan(values).any() else f"{values.mean():.2f}"


if __name__ == "__main__":
    main()
