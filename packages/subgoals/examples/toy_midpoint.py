"""The README example: learn midpoints with V(s, g) = -||s - g||.

Run: uv run python packages/subgoals/examples/toy_midpoint.py
"""

import torch

from subgoals import SubgoalConfig, SubgoalTrainer


def value(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """A toy goal-conditioned value: minus the straight-line distance, in 'steps'."""
    return -torch.linalg.vector_norm(state - goal, dim=-1)


# The authors' Safety-Gym setting (temperature 0.05, V clip [-150, 0]), smaller and faster.
config = SubgoalConfig.speis_safety_gym(hidden_sizes=(64, 64), learning_rate=1e-3)
trainer = SubgoalTrainer.create(state_dim=2, config=config, seed=0)
data = torch.Generator().manual_seed(0)  # the toy data's randomness, injected like everything
test_state, test_goal = (torch.rand(1000, 2, generator=data) * 8 - 4 for _ in range(2))
start, goal = torch.tensor([[-3.0, -2.0]]), torch.tensor([[1.0, 4.0]])  # midpoint (-1, 1)

for update in range(1001):
    if update % 250 == 0:
        with torch.no_grad():
            x, y = trainer.policy.mean(start, goal)[0].tolist()
            test_mean = trainer.policy.mean(test_state, test_goal)
        error = torch.linalg.vector_norm(test_mean - (test_state + test_goal) / 2, dim=1).mean()
        print(
            f"update {update:4d}: subgoal for (-3,-2) -> (1,4): ({x:+.2f}, {y:+.2f}); "
            f"mean distance to the midpoint on 1000 test tasks {error:.2f}"
        )
    # A batch of tasks (s, g) and, per row, one state from the 'buffer' as subgoal candidate.
    state, goals, candidates = (torch.rand(256, 2, generator=data) * 10 - 5 for _ in range(3))
    metrics = trainer.update(value, state, goals, candidates)

print({k: round(v, 3) for k, v in metrics.items() if k in ("subgoal/loss", "subgoal/weight_max")})
