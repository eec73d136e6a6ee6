"""Time one subgoal-policy update (SPEIS authors' sizes: batch 2048, 256×256 nets).

The value function is SPEIS-shaped: V(s, g) = min_k Q_k(s, π(s, g), g) with a 256×256 actor and
two 256×256 critics (random weights: timing only). Compared, interleaved, on the same inputs:

* ``subgoals``: ``SubgoalTrainer.update`` (one value call for all 4·B (state, goal) pairs);
* ``ris-style``: the same update written the way RIS/SPEIS code does it (four value calls,
  ``torch.distributions.Laplace``, ``F.softmax``, Adam) — our own re-implementation, used as
  the peer and as a cross-check: both must give the same loss on the same inputs;
* ``subgoals samples``: ``baseline="samples"`` with 10 draws (the Monte Carlo baseline).

Usage: ``uv run python benchmarks/bench_subgoals.py [--threads 1] [--device cpu] [--reps 15]``
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Callable

import torch
from _bench import interleaved_seconds, median_rows
from torch import nn

from subgoals import LaplaceSubgoalPolicy, SubgoalConfig, SubgoalTrainer


def mlp(sizes: list[int], generator: torch.Generator) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        linear = nn.Linear(a, b)
        with torch.no_grad():
            bound = 1.0 / a**0.5
            linear.weight.uniform_(-bound, bound, generator=generator)
            linear.bias.uniform_(-bound, bound, generator=generator)
        layers.append(linear)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class SpeisLikeValue(nn.Module):
    """V(s, g) = min over two critics of Q(s, tanh(actor(s, g)), g), always ≤ 0."""

    def __init__(self, state_dim: int, action_dim: int, hidden: int, seed: int) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.actor = mlp([2 * state_dim, hidden, hidden, action_dim], g)
        self.critics = nn.ModuleList(
            mlp([2 * state_dim + action_dim, hidden, hidden, 1], g) for _ in range(2)
        )

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        action = torch.tanh(self.actor(torch.cat([state, goal], -1)))
        x = torch.cat([state, action, goal], -1)
        q = torch.cat([c(x) for c in self.critics], -1).min(-1).values
        return -60.0 * torch.nn.functional.softplus(q)  # ~ −tens of steps


def ris_style_update(
    policy: LaplaceSubgoalPolicy,
    optimizer: torch.optim.Optimizer,
    value: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    state: torch.Tensor,
    goal: torch.Tensor,
    candidates: torch.Tensor,
    config: SubgoalConfig,
) -> float:
    """The update as RIS-style code writes it (four value calls; loss = −Σ w log π)."""
    mean, log_scale = policy(state, goal)
    dist = torch.distributions.Laplace(mean, log_scale.exp())
    with torch.no_grad():
        lo, hi = config.v_clip_min, config.v_clip_max
        v_policy = torch.stack([value(state, mean), value(mean, goal)], -1)
        v_policy = v_policy.clamp(lo, hi).abs().max(-1).values
        v_cand = torch.stack([value(state, candidates), value(candidates, goal)], -1)
        v_cand = v_cand.clamp(lo, hi).abs().max(-1).values
        weight = torch.nn.functional.softmax((v_policy - v_cand) / config.temperature, dim=0)
    loss = -(dist.log_prob(candidates).sum(-1) * weight).sum()
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch", type=int, default=2048)
    parser.add_argument("--state-dim", type=int, default=44)
    parser.add_argument("--reps", type=int, default=15)
    parser.add_argument("--updates-per-rep", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)

    d, b = args.state_dim, args.batch
    config = SubgoalConfig.speis_safety_gym()
    value = SpeisLikeValue(d, 2, 256, seed=1).to(device)
    for p in value.parameters():
        p.requires_grad_(False)
    g = torch.Generator().manual_seed(0)
    state, goal, candidates = (torch.randn(b, d, generator=g).to(device) for _ in range(3))

    ours = SubgoalTrainer.create(d, config, seed=0, device=device)
    sampled = SubgoalTrainer.create(
        d, SubgoalConfig.speis_safety_gym(baseline="samples", baseline_samples=10), device=device
    )
    peer_policy = LaplaceSubgoalPolicy.from_config(d, config, seed=0).to(device)
    peer_opt = torch.optim.Adam(peer_policy.parameters(), lr=config.learning_rate)

    # Cross-check on identical weights and inputs: the same loss.
    ours_loss = ours.update(value, state, goal, candidates)["subgoal/loss"]
    peer_loss = ris_style_update(peer_policy, peer_opt, value, state, goal, candidates, config)
    print(f"cross-check: loss subgoals {ours_loss:.6f}  ris-style {peer_loss:.6f}")

    runners: dict[str, Callable[[], object]] = {
        "subgoals": lambda: ours.update(value, state, goal, candidates),
        "ris-style": lambda: ris_style_update(
            peer_policy, peer_opt, value, state, goal, candidates, config
        ),
        "subgoals samples": lambda: sampled.update(value, state, goal, candidates),
    }
    for run in runners.values():  # warm-up
        for _ in range(3):
            run()
    sync()

    def repeated(run: Callable[[], object]) -> Callable[[], None]:
        def updates() -> None:
            for _ in range(args.updates_per_rep):
                run()

        return updates

    seconds = interleaved_seconds(
        {name: repeated(run) for name, run in runners.items()}, args.reps, sync
    )
    times = {name: [t / args.updates_per_rep * 1e3 for t in ts] for name, ts in seconds.items()}

    where = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    print(
        f"update time, batch {b}, state dim {d}, 256x256 subgoal policy, SPEIS-like V "
        f"(actor + 2 critics, 256x256), device {where}, threads {args.threads}, "
        f"{args.reps} interleaved reps x {args.updates_per_rep} updates"
    )
    for name, median, lo, hi, ratio in median_rows(times, "ris-style"):
        print(
            f"  {name:<17} median {median:8.2f} ms  (min {lo:7.2f}, "
            f"max {hi:7.2f})  ratio to ris-style {ratio:5.2f}"
        )


if __name__ == "__main__":
    main()
