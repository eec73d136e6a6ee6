"""Named defaults of a training: the learner config, the trainer config and the vector-env size.

The SPEIS family (speis, speis-nosafety) takes speis' presets (``speis.PRESETS``: the paper's or
the authors' code's values per env family) at this repo's CPU scale (:data:`CPU_SCALE`); SAC and
SAC-Lag take their own config defaults at the same scale. Every value a preset sets is a default
of the CLI, so ``--help`` shows it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from safe_sac import SACConfig, SACLagConfig
from safe_sac.trainer import TrainerConfig
from safenav_train.commands import RunOptions, Train
from safenav_train.envs import Family, env_family, env_slug, episode_limit
from safenav_train.registry import check_algo
from speis import PRESETS as SPEIS_PRESETS
from speis import SPEISConfig, get_preset

CPU_SCALE: dict[str, Any] = {"hidden_sizes": (64, 64), "batch_size": 256, "actor_lr": 3e-4}
"""This repo's CPU scale for every learner: 64×64 networks (SPEIS' subgoal policy too; authors:
256×256), batch 256 (authors: 2048 on a GPU) and actor lr 3e-4 (learned faster than the SPEIS
authors' 1e-4 at this repo's CPU budgets, see docs/RESULTS.md)."""
TRAINER = TrainerConfig(total_env_steps=70_000, learning_starts=5_000, updates_per_step=0.5)
"""The trainer defaults of every preset (the embedded default's budget: see docs/RESULTS.md
## speis for what it reaches and how long it takes on a 2-core CPU)."""
NUM_ENVS = 4
"""Parallel envs of every preset."""
DEFAULT_PRESET: dict[Family, str] = {
    "safety-gym": "safety-gym/authors-code",
    "polamp": "polamp/authors-code",
}
"""The SPEIS preset of each env family when ``--preset`` is not given."""


def preset_name(algo: str, env_id: str, preset: str | None) -> str | None:
    """The preset an algorithm uses on an env (None for SAC / SAC-Lag, which have none)."""
    if not check_algo(algo).uses_presets:
        if preset is not None:
            raise ValueError(
                f"--preset {preset!r} is for speis / speis-nosafety only, not algo {algo!r}"
            )
        return None
    name = preset or DEFAULT_PRESET[env_family(env_id)]
    get_preset(name)  # ValueError listing the valid names
    return name


def learner_defaults(algo: str, env_id: str, preset: str | None) -> SACConfig:
    """The learner config of ``algo`` on ``env_id`` under ``preset`` (see :func:`preset_name`)."""
    name = preset_name(algo, env_id, preset)
    if name is not None:
        base = SPEIS_PRESETS[name].config
        assert isinstance(base, SPEISConfig)
        sub = dataclasses.replace(base.subgoal, hidden_sizes=CPU_SCALE["hidden_sizes"])
        return dataclasses.replace(
            base,
            subgoal=sub,
            limit_horizon=episode_limit(env_id),
            safety=algo == "speis",
            **CPU_SCALE,
        )
    if algo == "sac-lag":
        return SACLagConfig(limit_horizon=episode_limit(env_id), **CPU_SCALE)
    return SACConfig(**CPU_SCALE)


def train_defaults(algo: str, env_id: str, preset: str | None = None) -> Train[Any]:
    """Every default of a training of ``algo`` on ``env_id`` under ``preset``."""
    return Train(
        learner=learner_defaults(algo, env_id, preset),
        trainer=dataclasses.replace(TRAINER, env_name=env_slug(env_id)),
        run=RunOptions(env=env_id, preset=preset_name(algo, env_id, preset), num_envs=NUM_ENVS),
    )
