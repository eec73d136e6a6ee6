"""Code the benchmark scripts share: SB3 peers, their deterministic episodes, interleaved timing.

The scripts import it by name (``import _bench``): run as ``uv run python benchmarks/x.py``, the
script's folder is on ``sys.path``; under pytest, ``benchmarks`` is on its ``pythonpath``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any


def sb3_her_sac(env: Any, policy_kwargs: dict[str, Any], **kw: Any) -> Any:
    """Stable-Baselines3's SAC with its ``HerReplayBuffer`` (4 ``future`` goals a transition) on
    the goal env ``env``, with ``policy_kwargs`` (``net_arch``, ...), on the CPU; ``kw`` adds SAC
    arguments."""
    from stable_baselines3 import SAC, HerReplayBuffer

    return SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs=policy_kwargs,
        device="cpu",
        **kw,
    )


def deterministic_episode(
    model: Any, env: Any, task: Any, seed: int | None = None
) -> tuple[dict[str, Any], float]:
    """One episode of ``env`` from ``task`` (``reset(seed=seed, options={"task": task})``) with
    the SB3 ``model``'s deterministic actions: the last step's info and the episode's summed
    ``info["cost"]``."""
    obs, _ = env.reset(seed=seed, options={"task": task})
    cost = 0.0
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        cost += info["cost"]
        if terminated or truncated:
            return info, cost


def interleaved_seconds(
    runners: dict[str, Callable[[], object]],
    reps: int,
    sync: Callable[[], object] = lambda: None,
) -> dict[str, list[float]]:
    """Wall-clock seconds of each runner's call, ``reps`` rounds that call every runner once in
    turn (so a slow phase of the machine hits all of them); ``sync`` runs before each start and
    stop (``torch.cuda.synchronize`` on a GPU)."""
    seconds: dict[str, list[float]] = {name: [] for name in runners}
    for _ in range(reps):
        for name, run in runners.items():
            sync()
            t0 = time.perf_counter()
            run()
            sync()
            seconds[name].append(time.perf_counter() - t0)
    return seconds


def median_rows(
    values: dict[str, list[float]], baseline: str
) -> Iterator[tuple[str, float, float, float, float]]:
    """Per entry of ``values``: its name, median, min, max, and its median over the median of
    ``values[baseline]``."""
    base = statistics.median(values[baseline])
    for name, v in values.items():
        median = statistics.median(v)
        yield name, median, min(v), max(v), median / base


def warm_trainer(app: Any, make_learner: Callable[[Any, int], Any]) -> Any:
    """An ``OffPolicyTrainer`` of the train app config ``app`` (``safenav_train.train_defaults``)
    run through its warm-up only (``learning_starts`` env steps of random actions, no update),
    in a temporary run folder: its ``buffer`` holds what the first update would sample from.
    ``make_learner(dims, seed)`` builds the learner."""
    import tempfile

    from safe_sac.trainer import OffPolicyTrainer, TrainerConfig
    from safenav_train.envs import make_vector_env

    with tempfile.TemporaryDirectory() as tmp:
        trainer = OffPolicyTrainer(
            make_vector_env(app.run.env, app.run.num_envs),
            make_learner,
            TrainerConfig(
                total_env_steps=app.trainer.learning_starts,
                learning_starts=app.trainer.learning_starts,
                runs_dir=tmp,
                progress_bar=False,
                tensorboard=False,
            ),
        )
        trainer.train()
    return trainer


def family_defaults(args: Any, defaults: dict[str, dict[str, Any]]) -> str:
    """The env family of ``args.env`` (``SystemExit`` naming an unknown id, or a family not in
    ``defaults``); every option of ``args`` left None is set to that family's default."""
    from safenav_envs.families import env_family

    try:
        family: str = env_family(args.env)
    except ValueError as err:
        raise SystemExit(f"--env {args.env!r}: {err}") from err
    if family not in defaults:
        raise SystemExit(f"--env {args.env!r} is a {family} env: {' or '.join(defaults)} envs only")
    for name, value in defaults[family].items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    return family


def positive_int(text: str) -> int:
    """An argparse ``type``: an int > 0 (argparse names the option and the value otherwise)."""
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be an int > 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """An argparse ``type``: a finite float > 0."""
    value = float(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """An argparse ``type``: a finite float >= 0."""
    value = float(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value
