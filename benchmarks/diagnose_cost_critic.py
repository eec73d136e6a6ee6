"""Does the cost critic see the collisions? Predicted vs realised discounted cost on validation tasks.

    uv run python benchmarks/diagnose_cost_critic.py <run folder or checkpoint> [--max-tasks N]

The deterministic policy drives one episode per validation task, as the evaluation does. At every
step t the script records the learner's cost critic Q_c(s_t, μ(s_t), g), aggregated over its heads
as in training. After the episode it computes the realised discounted cost-to-go
C_t = Σ_{k≥t} γ^(k−t) c_k, which is the target the critic is trained for. On the collision step c_k
is the run's ``collision_cost`` instead of the env's cost.

It prints the per-step limit d_step that the ``per_step`` λ rule compares a batch mean of Q_c
with, and the mean Q_c over the visited states. It also prints Q_c(s_0) next to C_0, for all
episodes and for those that collided. A critic far below C in collided episodes means λ is
steered by an optimistic cost estimate.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis

from safe_sac import aggregate
from safe_sac.evaluation import ActionScaler, ObsLayout


def main() -> None:
    _diagnosis.run(_diagnosis.parser(__doc__).parse_args(), report)


def report(args: argparse.Namespace) -> None:
    trained = _diagnosis.open_run(args.checkpoint)
    run_dir, meta, stem = trained.run_dir, trained.meta, trained.stem
    learner, env = trained.learner, trained.env
    cfg = learner.config
    heads = learner.nets.cost_heads
    if heads == 0:
        raise SystemExit(f"{stem}: the learner has no cost critic ({meta['algo']})")
    collision_cost = meta.get("trainer_overrides", {}).get("collision_cost")
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)
    tasks = list(env.unwrapped.validation_tasks())  # type: ignore[attr-defined]
    if args.max_tasks is not None:
        tasks = tasks[: args.max_tasks]
    gamma = float(cfg.gamma)
    how = getattr(cfg, "cost_aggregation", "min")
    q0, c0, collided, q_all = [], [], [], []
    for k, task in enumerate(tasks):
        obs, _ = env.reset(seed=args.seed + k, options={"task": task})
        qs, costs, hit = [], [], False
        while True:
            state, goal = layout.split(obs)
            action = learner.act(state, goal, deterministic=True)
            with torch.no_grad():
                x = torch.as_tensor(np.concatenate((state, goal), axis=-1))
                q = learner.nets.critic(x, torch.as_tensor(action))
                qs.append(float(aggregate(q[learner.nets.reward_heads :], how)[0]))
            obs, _, term, trunc, info = env.step(scaler.to_env(action)[0])
            hit = bool(info.get("collision", False))
            cost = float(info.get("cost", 0.0))
            costs.append(collision_cost if hit and collision_cost is not None else cost)
            if term or trunc:
                break
        togo = np.zeros(len(costs))
        acc = 0.0
        for t in range(len(costs) - 1, -1, -1):
            acc = costs[t] + gamma * acc
            togo[t] = acc
        q0.append(qs[0])
        c0.append(togo[0])
        collided.append(hit)
        q_all.extend(qs)
    q0a, c0a, hit_a = np.array(q0), np.array(c0), np.array(collided)
    limit = getattr(cfg, "lambda_limit", float("nan"))
    print(
        f"{run_dir.name} @ {stem.parent.name}: {len(tasks)} validation tasks, CR {hit_a.mean():.0%}"
    )
    print(
        f"lambda rule {getattr(cfg, 'lambda_rule', '-')}, limit {limit:.3f}, heads {heads} ({how})"
    )
    print(f"mean Q_c over visited states      {np.mean(q_all):8.2f}")
    print(f"all episodes:      Q_c(s0) {q0a.mean():8.2f}   realised C_0 {c0a.mean():8.2f}")
    if hit_a.any():
        print(
            f"collided episodes: Q_c(s0) {q0a[hit_a].mean():8.2f}   realised C_0 {c0a[hit_a].mean():8.2f}"
        )
    if (~hit_a).any():
        print(
            f"other episodes:    Q_c(s0) {q0a[~hit_a].mean():8.2f}   realised C_0 {c0a[~hit_a].mean():8.2f}"
        )


if __name__ == "__main__":
    main()
