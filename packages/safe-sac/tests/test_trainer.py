"""The off-policy trainer: autoreset handling, logging, seeding, checkpoint and exact resume."""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from safe_sac_testenvs import TINY_SAC, CountingEnv, counting_config, counting_vec
from safe_sac_testenvs import tiny_sac as sac

from safe_sac import SAC, EnvDims, SACConfig, SACLag, SACLagConfig
from safe_sac.replay import Demonstration
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig, claim_run_dir

TINY_LAG = SACLagConfig(hidden_sizes=(16,), batch_size=16, lambda_interval_steps=20, lambda_lr=0.05)


def sac_lag(dims: EnvDims, seed: int) -> SACLag:
    return SACLag(dims, TINY_LAG, seed=seed)


# keyword arguments of a call override these (functools.partial)
config = functools.partial(
    counting_config,
    learning_starts=10_000,
    epoch_env_steps=60,
    buffer_capacity=5_000,
    env_name="counting",
)


class _Joined:
    def __init__(self, batches: list[Any]) -> None:
        for name in ("obs", "next_obs", "cost", "terminated", "truncated"):
            setattr(self, name, np.concatenate([getattr(b, name) for b in batches]))


def all_transitions(trainer: OffPolicyTrainer) -> Any:
    buf, rng = trainer.buffer, np.random.default_rng(0)
    return _Joined([buf.sample(len(buf), rng) for _ in range(20)])


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_collision_cost_prices_collisions_in_the_buffer_only(tmp_path: Path, mode: str) -> None:
    envs = counting_vec(3, mode=mode, collisions=True)
    trainer = OffPolicyTrainer(
        envs, sac, config(tmp_path, run_name=mode, collision_cost=100.0, log_interval=300)
    )
    trainer.train()
    batch = all_transitions(trainer)
    # the counting env's last step t is odd exactly for collisions (a terminal step, not truncated)
    last = batch.next_obs[:, 3] == 1.0
    collided = last & (batch.next_obs[:, 1] % 2 == 1) & (batch.terminated == 1.0)
    assert collided.any() and (last & ~collided).any()
    np.testing.assert_array_equal(batch.cost[collided], 100.0)
    np.testing.assert_array_equal(batch.cost[~collided], batch.next_obs[~collided, 3])
    with (tmp_path / mode / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    logged = [float(r["charts/episode_cost"]) for r in rows if r["charts/episode_cost"]]
    assert logged and max(logged) <= 1.0  # the env's cost: 1 on the last step
    with pytest.raises(ValueError, match="collision_cost must be finite and >= 0"):
        config(tmp_path, collision_cost=-1.0)


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("goal", [False, True])
def test_no_transition_crosses_a_reset_and_final_cost_is_kept(
    tmp_path: Path, mode: str, goal: bool
) -> None:
    trainer = OffPolicyTrainer(
        counting_vec(3, goal=goal, mode=mode), sac, config(tmp_path, run_name=f"{mode}{goal}")
    )
    trainer.train()
    batch = all_transitions(trainer)
    # same episode uid, consecutive t: no transition from one episode into the next
    np.testing.assert_array_equal(batch.next_obs[:, 0], batch.obs[:, 0])
    np.testing.assert_array_equal(batch.next_obs[:, 1], batch.obs[:, 1] + 1)
    # cost 1 exactly on the final step of each episode (read from final_info in same_step mode)
    np.testing.assert_array_equal(batch.cost, batch.next_obs[:, 3])
    if not goal:  # (with goals, HER recomputes termination)
        assert np.all(
            batch.next_obs[batch.terminated, 3] == 1.0
        )  # (truncated also: cut at the end)
    # stored transitions = counted env steps (the NEXT_STEP reset steps are not transitions)
    assert len(trainer.buffer) == trainer.env_steps
    assert trainer.env_steps == 300 or trainer.env_steps in range(300, 303)


def test_run_folder_logs_and_eval(tmp_path: Path) -> None:
    cfg = config(tmp_path, learning_starts=100, tensorboard=True)
    result = OffPolicyTrainer(counting_vec(2), sac_lag, cfg, eval_env=CountingEnv()).train()
    run = result.run_dir
    assert run.parent == tmp_path and run.name.startswith("counting__sac_lag__seed0__")
    assert {"config.json", "progress.csv", "eval.csv", "tensorboard", "checkpoints"} <= {
        p.name for p in run.iterdir()
    }
    with (run / "progress.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [int(r["global_step"]) for r in rows] == sorted({int(r["global_step"]) for r in rows})
    assert rows[-1]["train/lambda"] != "" and rows[-1]["train/cost_critic_loss"] != ""
    with (run / "eval.csv").open() as f:
        evals = list(csv.DictReader(f))
    # boundaries are crossed by vector steps (NEXT_STEP reset steps add no env steps)
    eval_steps = [int(r["global_step"]) for r in evals]
    assert len(eval_steps) == 3 and eval_steps[-1] == 300
    assert all(k * 100 <= s < k * 100 + 2 for k, s in zip((1, 2), eval_steps, strict=False))
    for key in ("success_rate", "collision_rate", "mtsc", "ttr", "mean_return", "mean_cost"):
        assert f"eval/{key}" in evals[0]
    assert float(evals[-1]["eval/success_rate"]) == 1.0  # CountingEnv episodes end in success
    assert result.updates == 200


def _params(learner: SAC) -> list[torch.Tensor]:
    tensors, _ = learner.state_dict()
    return [tensors[k] for k in sorted(tensors)]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return [
            {k: v for k, v in r.items() if k not in ("time_s", "perf/sps")}
            for r in csv.DictReader(f)
        ]


@pytest.fixture
def deterministic() -> Any:
    torch.use_deterministic_algorithms(True)
    yield
    torch.use_deterministic_algorithms(False)


def test_same_seed_gives_identical_first_1000_updates(tmp_path: Path, deterministic: None) -> None:
    def run(name: str, seed: int) -> OffPolicyTrainer:
        cfg = config(
            tmp_path,
            total_env_steps=1100,
            learning_starts=100,
            run_name=name,
            seed=seed,
            eval_interval=0,
        )
        trainer = OffPolicyTrainer(counting_vec(2), sac_lag, cfg)
        trainer.train()
        assert trainer.updates == 1000
        return trainer

    a, b, c = run("a", 3), run("b", 3), run("c", 4)
    for p, q in zip(_params(a.learner), _params(b.learner), strict=True):  # type: ignore[arg-type]
        assert torch.equal(p, q)
    assert _rows(a.run_dir / "progress.csv") == _rows(b.run_dir / "progress.csv")
    assert any(
        not torch.equal(p, q) for p, q in zip(_params(a.learner), _params(c.learner), strict=True)
    )  # type: ignore[arg-type]


class KilledError(Exception):
    pass


@pytest.mark.parametrize(("beta", "n_step"), [(0.0, 1), (1.0, 3)])
def test_killed_run_resumes_exactly(
    tmp_path: Path, deterministic: None, beta: float, n_step: int
) -> None:
    kw: dict[str, Any] = dict(
        total_env_steps=600,
        learning_starts=60,
        checkpoint_interval=150,
        eval_interval=100,
        exploration_noise_beta=beta,
    )
    lag_config = dataclasses.replace(TINY_LAG, n_step=n_step)

    def sac_lag(dims: EnvDims, seed: int) -> SACLag:
        return SACLag(dims, lag_config, seed=seed)

    full = OffPolicyTrainer(
        counting_vec(2), sac_lag, config(tmp_path, run_name="full", **kw), eval_env=CountingEnv()
    )
    full.train()

    def kill(trainer: OffPolicyTrainer) -> None:
        if trainer.env_steps >= 400:  # after the checkpoint at 300, with rows written since
            raise KilledError

    part = OffPolicyTrainer(
        counting_vec(2), sac_lag, config(tmp_path, run_name="part", **kw), eval_env=CountingEnv()
    )
    with pytest.raises(KilledError):
        part.train(callback=kill)
    run = part.run_dir
    # a half-written checkpoint and a half-written CSV row must not matter
    (run / "checkpoints" / ".tmp_step_0000000450").mkdir()
    with (run / "progress.csv").open("a") as f:
        f.write("999,1,2")
    resumed = OffPolicyTrainer.resume(run, counting_vec(2), sac_lag, eval_env=CountingEnv())
    assert 300 <= resumed.env_steps < 302  # the checkpoint after step 300
    resumed.train()
    for p, q in zip(_params(full.learner), _params(resumed.learner), strict=True):  # type: ignore[arg-type]
        assert torch.equal(p, q)
    assert _rows(full.run_dir / "progress.csv") == _rows(run / "progress.csv")
    assert _rows(full.run_dir / "eval.csv") == _rows(run / "eval.csv")
    steps = [int(r["global_step"]) for r in _rows(run / "progress.csv")]
    assert steps == sorted(set(steps))  # nothing lost, nothing duplicated


def test_a_new_run_refuses_a_folder_that_holds_a_run(tmp_path: Path) -> None:
    cfg = config(
        tmp_path, total_env_steps=50, learning_starts=60, run_name="taken", eval_interval=0
    )
    OffPolicyTrainer(counting_vec(1), sac, cfg).train()
    before = (tmp_path / "taken" / "progress.csv").read_text()
    with pytest.raises(ValueError, match="already holds a run"):
        OffPolicyTrainer(counting_vec(1), sac, cfg).train()
    assert (tmp_path / "taken" / "progress.csv").read_text() == before  # nothing overwritten


def test_run_folders_claimed_in_the_same_second_are_distinct(tmp_path: Path) -> None:
    name = "Env__speis__seed0__20261214-225607"
    paths = [claim_run_dir(tmp_path / "runs", name) for _ in range(3)]
    assert [p.name for p in paths] == [name, f"{name}-2", f"{name}-3"]
    assert all(p.is_dir() and not any(p.iterdir()) for p in paths)


def test_default_named_runs_never_share_a_folder(tmp_path: Path) -> None:
    # both names carry the same second-resolution stamp unless the clock ticks in between;
    # either way each trainer must own its folder and both runs must complete
    cfg = config(tmp_path, total_env_steps=20, learning_starts=60, eval_interval=0)
    first = OffPolicyTrainer(counting_vec(1), sac, cfg)
    second = OffPolicyTrainer(counting_vec(1), sac, cfg)
    assert first.run_dir != second.run_dir
    assert first.run_dir.parent == second.run_dir.parent == tmp_path
    for trainer in (first, second):
        trainer.train()
        assert (trainer.run_dir / "config.json").is_file()


def test_resume_needs_a_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not a run folder"):
        OffPolicyTrainer.resume(tmp_path / "nothing", counting_vec(1), sac)


def test_pendulum_with_gymnasium_make_vec(tmp_path: Path) -> None:
    envs = gym.make_vec("Pendulum-v1", num_envs=2)
    cfg = config(
        tmp_path,
        total_env_steps=500,
        learning_starts=200,
        max_episode_steps=None,
        eval_episodes=1,
        eval_interval=0,
    )
    result = OffPolicyTrainer(envs, sac, cfg, eval_env=gym.make("Pendulum-v1")).train()
    assert result.updates == 100 and result.final_eval is not None
    assert result.final_eval.mean_length == 200.0


def test_config_validation(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="total_env_steps"):
        TrainerConfig(total_env_steps=0)
    with pytest.raises(ValueError, match="updates_per_step"):
        TrainerConfig(updates_per_step=-1.0)
    with pytest.raises(ValueError, match="max_episode_steps"):
        OffPolicyTrainer(counting_vec(1), sac, config(tmp_path, max_episode_steps=None))


def test_updates_wait_for_a_finished_episode_without_a_burst(tmp_path: Path) -> None:
    # Pendulum episodes last 200 steps: with 2 envs nothing is sampleable before 400 env steps
    envs = gym.make_vec("Pendulum-v1", num_envs=2)
    cfg = config(
        tmp_path, total_env_steps=500, learning_starts=100, max_episode_steps=None, eval_interval=0
    )
    result = OffPolicyTrainer(envs, sac, cfg).train()
    assert result.updates == 100  # counted from step 400, not owed since step 100


def test_progress_bar_shows_a_dash_before_the_first_evaluation() -> None:
    from safe_sac.trainer import _rate

    assert _rate(None) == "-"
    assert _rate(float("nan")) == "-"
    assert _rate(0.5) == "0.50"


@pytest.mark.parametrize("hold", [1, 4])
def test_warmup_actions_are_held_for_warmup_action_hold_steps(tmp_path: Path, hold: int) -> None:
    envs = counting_vec(2)
    seen: list[np.ndarray] = []
    step = envs.step

    def recording_step(actions: Any) -> Any:
        seen.append(np.array(actions, copy=True))
        return step(actions)

    envs.step = recording_step  # type: ignore[method-assign]
    cfg = config(tmp_path, total_env_steps=24, warmup_action_hold=hold, eval_interval=0)
    OffPolicyTrainer(envs, sac, cfg).train()
    a = np.array(seen[:12])  # the warm-up vector steps (learning_starts is 10k)
    for start in range(0, 12, hold):
        np.testing.assert_array_equal(
            a[start : start + hold],
            np.repeat(a[start : start + 1], len(a[start : start + hold]), axis=0),
        )
        if start + hold < 12:
            assert not np.array_equal(a[start], a[start + hold])
    with pytest.raises(ValueError, match="warmup_action_hold must be >= 1, got 0"):
        config(tmp_path, warmup_action_hold=0)


def test_colored_exploration_noise_is_one_sequence_per_episode(tmp_path: Path) -> None:
    envs = counting_vec(2)
    cfg = config(
        tmp_path,
        total_env_steps=2400,
        learning_starts=24,
        exploration_noise_beta=2.0,
        eval_interval=0,
    )
    trainer = OffPolicyTrainer(envs, sac, cfg)
    calls: list[tuple[np.ndarray, np.ndarray | None]] = []
    act = trainer.learner.act

    def recording_act(obs: Any, goal: Any, deterministic: bool = False, noise: Any = None) -> Any:
        if not deterministic:
            calls.append(
                (trainer.collector.staging.length.copy(), None if noise is None else noise.copy())
            )
        return act(obs, goal, deterministic=deterministic, noise=noise)

    trainer.learner.act = recording_act  # type: ignore[method-assign]
    trainer.train()
    assert len(calls) > 1000 and all(noise is not None for _, noise in calls)
    # per env, consecutive steps of one episode are correlated (white noise: about 0)
    pairs = [
        (calls[j][1][i], calls[j + 1][1][i])  # type: ignore[index]
        for j in range(len(calls) - 1)
        for i in range(2)
        if calls[j + 1][0][i] == calls[j][0][i] + 1
    ]
    now, nxt = (np.concatenate(p) for p in zip(*pairs, strict=True))
    assert np.corrcoef(now, nxt)[0, 1] > 0.5
    # a new episode starts a new, independent sequence
    starts = [
        (calls[j][1][i], calls[j + 1][1][i])  # type: ignore[index]
        for j in range(len(calls) - 1)
        for i in range(2)
        if calls[j + 1][0][i] == 0 and calls[j][0][i] > 0
    ]
    last, first = (np.concatenate(p) for p in zip(*starts, strict=True))
    assert len(starts) > 100 and abs(np.corrcoef(last, first)[0, 1]) < 0.25
    with pytest.raises(
        ValueError, match="exploration_noise_beta must be finite and >= 0, got -0.5"
    ):
        config(tmp_path, exploration_noise_beta=-0.5)
    with pytest.raises(
        ValueError, match="exploration_noise_beta must be finite and >= 0, got True"
    ):
        config(tmp_path, exploration_noise_beta=True)


def test_n_step_learners_get_n_step_batches(tmp_path: Path) -> None:
    """The learner's BatchRequest carries n_step and γ; its batches hold each sample's γ^m."""
    seen: list[Any] = []

    def n_step_sac(dims: EnvDims, seed: int) -> SAC:
        learner = SAC(dims, dataclasses.replace(TINY_SAC, n_step=4), seed=seed)
        update = learner.update

        def recording_update(batch: Any) -> Any:
            seen.append(batch.discount)
            return update(batch)

        learner.update = recording_update  # type: ignore[method-assign]
        return learner

    cfg = config(tmp_path, total_env_steps=200, learning_starts=60, eval_interval=0)
    trainer = OffPolicyTrainer(counting_vec(2), n_step_sac, cfg)
    assert trainer.learner.batch_request.n_step == 4
    trainer.train()
    assert seen and all(d is not None for d in seen)
    powers = torch.log(torch.cat(seen)) / math.log(0.99)  # m in γ^m
    assert torch.allclose(powers, powers.round(), atol=1e-3)
    assert powers.min() >= 1 - 1e-3 and powers.max() <= 4 + 1e-3 and powers.max() > 1.5
    with pytest.raises(ValueError, match="n_step must be an integer >= 1, got 0"):
        SACConfig(n_step=0)
    from safe_sac import BatchRequest

    with pytest.raises(ValueError, match=r"gamma must be in \(0, 1\] for n_step > 1, got None"):
        BatchRequest(8, n_step=2)


def _driven_episode(env: gym.Env[Any, Any], seed: int, action: float) -> dict[str, Any]:
    """One episode of ``env`` with a constant env action, as add_demonstration takes it."""
    obs, _ = env.reset(seed=seed)
    out: dict[str, Any] = {"observations": [obs], "actions": [], "rewards": [], "costs": []}
    out["collisions"] = []
    while True:
        obs, reward, term, trunc, info = env.step(np.array([action], np.float32))
        out["observations"].append(obs)
        out["actions"].append([action])
        out["rewards"].append(reward)
        out["costs"].append(info["cost"])
        out["collisions"].append(info["collision"])
        if term or trunc:
            return {**out, "terminated": term, "truncated": trunc}


@pytest.mark.parametrize("goal", [False, True])
def test_demonstrations_are_stored_as_the_trainer_stores_its_own(
    tmp_path: Path, goal: bool
) -> None:
    """A demonstration lands in the buffer whole: its observations, its actions scaled to the
    policy's [-1, 1], collision_cost applied; it counts as a demonstration, not as env steps,
    and a resumed run still holds it."""
    cfg = config(
        tmp_path,
        run_name=f"demo{goal}",
        collision_cost=50.0,
        total_env_steps=40,
        checkpoint_interval=20,
        eval_interval=0,
    )
    trainer = OffPolicyTrainer(counting_vec(2, goal=goal, collisions=True), sac, cfg)
    env = CountingEnv(7, goal=goal, collisions=True)
    episodes = [_driven_episode(env, seed, 1.0) for seed in range(6)]
    assert any(any(e["collisions"]) for e in episodes)
    for e in episodes:
        trainer.add_demonstration(Demonstration(**e))
    n = sum(len(e["actions"]) for e in episodes)
    assert (trainer.demo_episodes, trainer.demo_transitions) == (6, n)
    assert len(trainer.buffer) == n and trainer.env_steps == 0
    batch = all_transitions(trainer)
    np.testing.assert_array_equal(batch.obs[:, 0] // 100_000, 7)  # every row is the demo env's
    stored = list(trainer.buffer.episodes())
    assert [len(s.action) for s in stored] == [len(e["actions"]) for e in episodes]
    for s, e in zip(stored, episodes, strict=True):
        states = [o["observation"] if goal else o for o in e["observations"]]
        np.testing.assert_array_equal(s.obs, np.stack(states))
        np.testing.assert_array_equal(s.reward, np.asarray(e["rewards"], np.float32))
    # the env action 1.0 of the [-2, 2] box is the policy action 0.5
    np.testing.assert_allclose(np.concatenate([s.action for s in stored]), 0.5)
    collided = batch.next_obs[:, 3] == 1.0
    collided &= (batch.next_obs[:, 1] % 2 == 1) & (batch.terminated == 1.0)
    if not goal:
        assert collided.any()
        np.testing.assert_array_equal(batch.cost[collided], 50.0)
    trainer.train()
    assert trainer.env_steps >= 40 and len(trainer.buffer) == n + trainer.env_steps
    resumed = OffPolicyTrainer.resume(
        tmp_path / f"demo{goal}", counting_vec(2, goal=goal, collisions=True), sac
    )
    assert (resumed.demo_episodes, resumed.demo_transitions) == (6, n)
    assert len(resumed.buffer) == len(trainer.buffer)


def test_a_bad_demonstration_is_refused_with_the_field_named(tmp_path: Path) -> None:
    trainer = OffPolicyTrainer(counting_vec(2), sac, config(tmp_path, run_name="bad"))
    e = _driven_episode(CountingEnv(), 0, 0.5)
    T = len(e["actions"])
    with pytest.raises(ValueError, match=f"needs len\\(actions\\) \\+ 1 = {T + 1} observations"):
        trainer.add_demonstration(Demonstration(**{**e, "observations": e["observations"][:-1]}))
    with pytest.raises(ValueError, match=f"rewards must have {T} entries"):
        trainer.add_demonstration(Demonstration(**{**e, "rewards": e["rewards"][:-1]}))
    with pytest.raises(ValueError, match="costs must be finite"):
        trainer.add_demonstration(Demonstration(**{**e, "costs": [math.nan] * T}))
    with pytest.raises(ValueError, match="must end"):
        trainer.add_demonstration(Demonstration(**{**e, "terminated": False, "truncated": False}))
    with pytest.raises(ValueError, match="inside the action space"):
        trainer.add_demonstration(Demonstration(**{**e, "actions": [[3.0]] * T}))
    with pytest.raises(ValueError, match="at least one step"):
        trainer.add_demonstration(
            Demonstration([e["observations"][0]], [], [], [], [], True, False)
        )
    assert trainer.demo_episodes == 0 and len(trainer.buffer) == 0


def test_background_evaluations_log_what_inline_ones_do(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import safe_sac.progress as trainer_module  # the loops fork through RunProgress.evaluate_now

    forks: list[int] = []
    real = trainer_module.ForkedEvaluation

    def counted(fn: Any) -> Any:
        forks.append(1)
        return real(fn)

    monkeypatch.setattr(trainer_module, "ForkedEvaluation", counted)
    runs = {}
    for background in (True, False):
        cfg = config(
            tmp_path,
            total_env_steps=520,
            learning_starts=100,
            checkpoint_interval=200,
            run_name=f"bg{background}",
            eval_in_background=background,
        )
        trainer = OffPolicyTrainer(counting_vec(2), sac_lag, cfg, eval_env=CountingEnv())
        result = trainer.train()
        runs[background] = (trainer, result)
    # evaluations at ~100..500 and the final one: the 5 before the end ran in a child
    assert len(forks) == (5 if trainer_module.can_fork() else 0)
    (bg, bg_result), (inline, inline_result) = runs[True], runs[False]
    assert _rows(bg.run_dir / "eval.csv") == _rows(inline.run_dir / "eval.csv")
    assert len(_rows(bg.run_dir / "eval.csv")) == 6
    assert _rows(bg.run_dir / "progress.csv") == _rows(inline.run_dir / "progress.csv")
    assert bg_result.final_eval == inline_result.final_eval
    for p, q in zip(_params(bg.learner), _params(inline.learner), strict=True):  # type: ignore[arg-type]
        assert torch.equal(p, q)
    # the checkpoints hold the same last evaluation (collected before each checkpoint)
    assert bg.progress.last_eval == inline.progress.last_eval
