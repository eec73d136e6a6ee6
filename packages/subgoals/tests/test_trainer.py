import json
import math
import tempfile
from pathlib import Path

import pytest
import torch
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from safetensors import safe_open
from subgoals_strategies import configs, dims, distance_value, random_batch, seeds, small_policy

from subgoals import LaplaceSubgoalPolicy, SubgoalConfig, SubgoalTrainer, subgoal_cost

SMALL = SubgoalConfig(hidden_sizes=(32, 32), learning_rate=3e-3)


def test_the_mean_moves_to_the_midpoint_candidate() -> None:
    """V(s, g) = −‖s − g‖, s = (0, 0), g = (10, 0), candidates on a grid: the cheapest candidate
    is the midpoint (5, 0) (ψ = 5); the mean must end there."""
    xs, ys = torch.meshgrid(torch.arange(11.0), torch.arange(-3.0, 4.0), indexing="ij")
    candidates = torch.stack([xs.flatten(), ys.flatten()], dim=1)  # 77 candidates
    batch = candidates.shape[0]
    state = torch.zeros(batch, 2)
    goal = torch.tensor([10.0, 0.0]).expand(batch, 2)
    trainer = SubgoalTrainer.create(2, SMALL, seed=0)
    midpoint = torch.tensor([5.0, 0.0])

    def distance() -> float:
        with torch.no_grad():
            return float(torch.linalg.vector_norm(trainer.policy.mean(state, goal)[0] - midpoint))

    start = distance()
    for _ in range(300):
        metrics = trainer.update(distance_value, state, goal, candidates)
    end = distance()
    assert start > 3.0
    assert end < 0.25, (start, end)
    # Nearly all weight on the midpoint and its two neighbours (ψ = √26).
    assert metrics["subgoal/weight_max"] > 0.7
    assert metrics["subgoal/policy_cost_mean"] < 5.1


@settings(max_examples=8)
@given(
    points=st.lists(
        st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=3, max_size=8, unique=True
    ),
    task=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    seed=st.integers(0, 100),
)
def test_updates_move_the_mean_toward_the_cheapest_candidate(
    points: list[tuple[float, float]], task: tuple[float, float, float, float], seed: int
) -> None:
    candidates = torch.tensor(points)
    batch = candidates.shape[0]
    state = torch.tensor(task[:2]).expand(batch, 2)
    goal = torch.tensor(task[2:]).expand(batch, 2)
    config = SubgoalConfig(hidden_sizes=(32, 32), learning_rate=3e-3, temperature=0.05)
    cost, _ = subgoal_cost(distance_value, state, goal, candidates.unsqueeze(0), config)
    best, second = torch.sort(cost[0]).values[:2]
    assume(float(second - best) > 0.5)  # a clear winner: its weight is ≥ 1 − B·e^(−10)
    target = candidates[int(torch.argmin(cost[0]))]
    trainer = SubgoalTrainer.create(2, config, seed=seed)

    def distance() -> float:
        with torch.no_grad():
            return float(
                torch.linalg.vector_norm(trainer.policy.mean(state[:1], goal[:1])[0] - target)
            )

    before = distance()
    for _ in range(150):
        trainer.update(distance_value, state, goal, candidates)
    after = distance()
    assert after < 0.5 * before + 0.05, (before, after)


def test_learns_midpoints_across_tasks() -> None:
    """Fresh random tasks and random buffer candidates each update (the SPEIS setting): the
    predicted subgoal approaches the midpoint of s and g on held-out tasks."""
    generator = torch.Generator().manual_seed(0)
    config = SubgoalConfig(hidden_sizes=(64, 64), learning_rate=1e-3, temperature=1.0)
    trainer = SubgoalTrainer.create(2, config, seed=0)
    eval_state, eval_goal, _ = random_batch(99, 512, 2)

    def midpoint_error() -> float:
        with torch.no_grad():
            mean = trainer.policy.mean(eval_state, eval_goal)
        return float(torch.linalg.vector_norm(mean - (eval_state + eval_goal) / 2, dim=1).mean())

    before = midpoint_error()
    for _ in range(400):
        state, goal, candidates = (
            torch.rand(256, 2, generator=generator) * 10 - 5 for _ in range(3)
        )
        trainer.update(distance_value, state, goal, candidates)
    after = midpoint_error()
    assert after < 0.4 * before, (before, after)


def test_update_metrics_and_counters() -> None:
    trainer = SubgoalTrainer.create(3, SMALL)
    assert trainer.optimizer.param_groups[0]["lr"] == SMALL.learning_rate
    state, goal, candidates = random_batch(0, 16, 3)
    metrics = trainer.update(distance_value, state, goal, candidates)
    assert trainer.num_updates == 1
    expected = {
        "loss", "weight_max", "weight_effective_sample_size", "advantage_mean", "advantage_std",
        "advantage_positive_fraction", "candidate_cost_mean", "policy_cost_mean",
        "log_prob_mean", "log_scale_mean", "value_clipped_fraction", "grad_norm", "num_updates",
    }  # fmt: skip
    assert set(metrics) == {f"subgoal/{k}" for k in expected}
    assert all(isinstance(v, float) and math.isfinite(v) for v in metrics.values())
    assert 1.0 <= metrics["subgoal/weight_effective_sample_size"] <= 16.0 + 1e-4


def test_gradient_clipping() -> None:
    state, goal, candidates = random_batch(0, 16, 3, spread=50.0)
    clipped = SubgoalTrainer.create(3, SubgoalConfig(hidden_sizes=(8,), max_grad_norm=1e-3))
    before = [p.detach().clone() for p in clipped.policy.parameters()]
    metrics = clipped.update(distance_value, state, goal, candidates)
    assert metrics["subgoal/grad_norm"] > 1e-3  # the norm before clipping is reported
    after = torch.cat([g.flatten() for g in (p.grad for p in clipped.policy.parameters())])
    assert float(torch.linalg.vector_norm(after)) <= 1e-3 * (1 + 1e-4)
    assert any(
        not torch.equal(a, b) for a, b in zip(before, clipped.policy.parameters(), strict=True)
    )


def params(trainer: SubgoalTrainer) -> list[torch.Tensor]:
    return [p.detach().clone() for p in trainer.policy.parameters()]


def test_bad_input_takes_no_step() -> None:
    trainer = SubgoalTrainer.create(2, SMALL)
    state, goal, candidates = random_batch(0, 8, 2)
    before = params(trainer)
    bad = candidates.clone()
    bad[0, 0] = float("inf")
    with pytest.raises(ValueError, match="candidates holds NaN or inf"):
        trainer.update(distance_value, state, goal, bad)
    with pytest.raises(ValueError, match="goal must have 8 rows"):
        trainer.update(distance_value, state, goal[:4], candidates)
    # Finite inputs, but a policy whose log-likelihood overflows: refused, no step.
    with torch.no_grad():
        trainer.policy.head.bias[:2] = 3e38
        trainer.policy.head.bias[2:] = -1e3
    before = params(trainer)
    with pytest.raises(ValueError, match="non-finite subgoal loss"):
        trainer.update(lambda s, g: -torch.ones(s.shape[0]), state, goal, candidates)
    assert all(torch.equal(a, b) for a, b in zip(before, params(trainer), strict=True))
    assert trainer.num_updates == 0


def test_policy_and_config_must_agree() -> None:
    with pytest.raises(ValueError, match="hidden_sizes"):
        SubgoalTrainer(small_policy(2, hidden=(16, 16)), SubgoalConfig(hidden_sizes=(8,)))
    with pytest.raises(ValueError, match="log_scale_max"):
        SubgoalTrainer(
            LaplaceSubgoalPolicy(2, (8,), log_scale_max=1.0), SubgoalConfig(hidden_sizes=(8,))
        )
    with pytest.raises(TypeError, match="LaplaceSubgoalPolicy"):
        SubgoalTrainer(torch.nn.Linear(2, 2), SMALL)  # type: ignore[arg-type]


def test_sampled_baseline_leaves_the_global_rng_alone() -> None:
    config = SubgoalConfig(hidden_sizes=(8,), baseline="samples", baseline_samples=3)
    trainer = SubgoalTrainer.create(2, config)
    state, goal, candidates = random_batch(0, 8, 2)
    before = torch.random.get_rng_state()
    trainer.update(distance_value, state, goal, candidates)
    assert torch.equal(torch.random.get_rng_state(), before)


# ---------------------------------------------------------------------- checkpoints
@pytest.mark.parametrize("baseline", ["mean", "samples"])
def test_save_load_round_trip(tmp_path: Path, baseline: str) -> None:
    config = SubgoalConfig(
        hidden_sizes=(16, 8), learning_rate=1e-3, baseline=baseline, baseline_samples=3,  # type: ignore[arg-type]
        temperature=0.29, max_grad_norm=10.0,
    )  # fmt: skip
    trainer = SubgoalTrainer.create(3, config, seed=5)
    batches = [random_batch(i, 12, 3) for i in range(4)]
    for batch in batches[:2]:
        trainer.update(distance_value, *batch)
    trainer.save(tmp_path / "ckpt")
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == [
        "subgoal_trainer.json",
        "subgoal_trainer.safetensors",
    ]
    loaded = SubgoalTrainer.load(tmp_path / "ckpt")
    assert loaded.config == config
    assert loaded.num_updates == 2
    assert loaded.seed == 5
    for key, value in trainer.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key
    # Training on continues identically (weights, Adam moments and the generator all restored).
    for batch in batches[2:]:
        assert trainer.update(distance_value, *batch) == loaded.update(distance_value, *batch)
    assert all(torch.equal(a, b) for a, b in zip(params(trainer), params(loaded), strict=True))


@settings(max_examples=12)
@given(config=configs(), dim=dims, seed=seeds, n_updates=st.integers(0, 3))
def test_round_trip_property(config: SubgoalConfig, dim: int, seed: int, n_updates: int) -> None:
    trainer = SubgoalTrainer.create(dim, config, seed=seed)
    for i in range(n_updates):
        trainer.update(distance_value, *random_batch(seed + i, 6, dim))
    with tempfile.TemporaryDirectory() as directory:
        trainer.save(directory)
        loaded = SubgoalTrainer.load(directory)
    assert loaded.config == config
    assert (loaded.num_updates, loaded.seed) == (n_updates, seed)
    original, restored = trainer.state_dict(), loaded.state_dict()
    assert original.keys() == restored.keys()
    assert all(torch.equal(original[k], restored[k]) for k in original)
    state, goal, _ = random_batch(seed, 4, dim)
    assert torch.equal(trainer.policy.mean(state, goal), loaded.policy.mean(state, goal))


def test_checkpoint_is_plain_safetensors_and_json(tmp_path: Path) -> None:
    trainer = SubgoalTrainer.create(2, SMALL)
    trainer.update(distance_value, *random_batch(0, 4, 2))
    trainer.save(tmp_path)
    meta = json.loads((tmp_path / "subgoal_trainer.json").read_text())
    assert meta["format"] == "subgoals.SubgoalTrainer"
    assert meta["state_dim"] == 2
    assert SubgoalConfig.from_dict(meta["config"]) == SMALL
    with safe_open(str(tmp_path / "subgoal_trainer.safetensors"), framework="pt") as f:
        keys = set(f.keys())
    assert "policy.head.weight" in keys
    assert "optimizer.0.exp_avg" in keys
    assert "generator_state" in keys


def test_load_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="subgoal_trainer.json"):
        SubgoalTrainer.load(tmp_path / "missing")
    trainer = SubgoalTrainer.create(2, SMALL)
    trainer.save(tmp_path)
    meta_path = tmp_path / "subgoal_trainer.json"
    good = json.loads(meta_path.read_text())
    config = good["config"]
    refusals: list[tuple[object, str]] = [
        (good | {"format": "something.else"}, "not a subgoals.SubgoalTrainer checkpoint"),
        (good | {"version": 99}, "version 99"),
        ({k: v for k, v in good.items() if k != "seed"}, "'seed'"),
        (good | {"state_dim": 3}, r"policy\.\S+ has shape"),
        (good | {"config": config | {"hidden_sizes": [16]}}, "missing"),
        (good | {"config": config | {"temperature": -1.0}}, "temperature"),
        (good | {"seed": "zero"}, "seed must be an int"),
        (good | {"state_dim": 0}, "state_dim"),
        (good | {"num_updates": -1}, "num_updates"),
    ]
    meta_path.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        SubgoalTrainer.load(tmp_path)
    for meta, match in refusals:
        meta_path.write_text(json.dumps(meta))
        with pytest.raises(ValueError, match=match):
            SubgoalTrainer.load(tmp_path)
    meta_path.write_text(json.dumps(good))
    assert SubgoalTrainer.load(tmp_path).num_updates == 0


def test_load_state_dict_rejects_foreign_tensors() -> None:
    trainer = SubgoalTrainer.create(2, SMALL)
    state = trainer.state_dict()
    with pytest.raises(ValueError, match="unexpected tensors"):
        trainer.load_state_dict(state | {"critic.weight": torch.zeros(1)})
    with pytest.raises(ValueError, match="unknown parameter indices"):
        trainer.load_state_dict(state | {"optimizer.99.exp_avg": torch.zeros(1)})


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_update_and_cross_device_checkpoint(tmp_path: Path) -> None:
    config = SubgoalConfig(hidden_sizes=(16,), baseline="samples", baseline_samples=2)
    trainer = SubgoalTrainer.create(2, config, device="cuda")
    batch = tuple(t.cuda() for t in random_batch(0, 8, 2))
    trainer.update(distance_value, *batch)
    draws = trainer.policy.sample(batch[0], batch[1], 3, torch.Generator().manual_seed(0))
    assert draws.device.type == "cuda"
    trainer.save(tmp_path)
    with pytest.warns(RuntimeWarning, match="re-seeding"):
        on_cpu = SubgoalTrainer.load(tmp_path, device="cpu")
    cpu_batch = tuple(t.cpu() for t in batch)
    torch.testing.assert_close(
        on_cpu.policy.mean(*cpu_batch[:2]), trainer.policy.mean(*batch[:2]).cpu()
    )
    on_cpu.update(distance_value, *cpu_batch)
