"""How the AWR temperature changes what the toy of the README learns (V(s, g) = −‖s − g‖).

For each temperature: 1500 updates on random tasks with random candidates in [−5, 5]², then the
mean and median distance of the predicted subgoal to the true midpoint on 1000 interior test
tasks, and the effective sample size 1/Σw² of the last update's weights.

Run: uv run python packages/subgoals/examples/temperature_sweep.py
"""

import torch

from subgoals import SubgoalConfig, SubgoalTrainer

torch.set_num_threads(1)


def value(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    return -torch.linalg.vector_norm(state - goal, dim=-1)


tests = torch.Generator().manual_seed(5)
test_state, test_goal = (torch.rand(1000, 2, generator=tests) * 8 - 4 for _ in range(2))

for temperature in (0.05, 0.3, 1.0, 3.0):
    config = SubgoalConfig(hidden_sizes=(64, 64), learning_rate=1e-3, temperature=temperature)
    trainer = SubgoalTrainer.create(2, config, seed=0)
    data = torch.Generator().manual_seed(0)
    report = []
    for update in range(1501):
        if update % 500 == 0:
            with torch.no_grad():
                mean = trainer.policy.mean(test_state, test_goal)
            error = torch.linalg.vector_norm(mean - (test_state + test_goal) / 2, dim=1)
            report.append(f"{update}: {error.mean():.2f}/{error.median():.2f}")
        state, goal, candidates = (torch.rand(256, 2, generator=data) * 10 - 5 for _ in range(3))
        metrics = trainer.update(value, state, goal, candidates)
    ess = metrics["subgoal/weight_effective_sample_size"]
    print(
        f"temperature {temperature:<5} midpoint error mean/median after "
        f"{', '.join(report)}; effective sample size {ess:.1f} of 256"
    )
