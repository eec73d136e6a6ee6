"""Named defaults of a training: the learner config, the trainer config and the run options.

The SPEIS family (speis, speis-nosafety) takes speis' presets (``speis.PRESETS``: the paper's or
the authors' code's values per env family) at this repo's CPU scale (:data:`CPU_SCALE`); SAC and
SAC-Lag take their own config defaults at the same scale. :data:`RECIPES` are the trainings of
``docs/RESULTS.md`` worth repeating: one algorithm on one env, with the values that differ from
its preset. Every value a preset or a recipe sets is a default of the CLI, so ``--help`` shows it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from safe_sac.cpo_config import CPOConfig
from safe_sac.sac_config import SACConfig, SACLagConfig
from safe_sac.sac_ncmp_config import SACNCMPConfig
from safe_sac.trainer_config import TrainerConfig
from safenav_train.commands import RunOptions, Train
from safenav_train.envs import (
    Family,
    check_variant,
    env_family,
    env_slug,
    episode_limit,
    goal_frame_spec,
)
from safenav_train.registry import AnyConfig, check_algo, check_env
from speis.config import PRESETS as SPEIS_PRESETS
from speis.config import SPEISConfig

CPU_SCALE: dict[str, Any] = {"hidden_sizes": (64, 64), "batch_size": 256, "actor_lr": 3e-4}
"""This repo's CPU scale for every learner: 64×64 networks (SPEIS' subgoal policy too; authors:
256×256), batch 256 (authors: 2048 on a GPU) and actor lr 3e-4 (learned faster than the SPEIS
authors' 1e-4 at this repo's CPU budgets, see docs/RESULTS.md)."""
TRAINER = TrainerConfig(total_env_steps=70_000, learning_starts=5_000, updates_per_step=0.5)
"""The trainer defaults of every preset (the embedded default's budget: see docs/RESULTS.md
## speis for what it reaches and how long it takes on a 2-core CPU)."""
NUM_ENVS = 4
"""Parallel envs of every preset."""
ON_POLICY_TRAINER = TrainerConfig(
    total_env_steps=1_000_000, learning_starts=0, epoch_env_steps=20_000, eval_interval=100_000
)
"""The trainer defaults of the on-policy algorithms (cpo): no warm-up, epochs of 20k env steps
(OmniSafe's CPO), an evaluation every 5 epochs, 1M steps (15 to 25 minutes on this CPU)."""
ON_POLICY_NUM_ENVS = 32
"""Parallel envs of the on-policy algorithms (an epoch is 625 steps of each, past the Goal
tasks' 600-step limit, so episodes finish inside an epoch)."""
DEFAULT_PRESET: dict[Family, str] = {
    "safety-gym": "safety-gym/authors-code",
    "polamp": "polamp/authors-code",
}
"""The SPEIS preset of each env family when ``--preset`` is not given."""


@dataclass(frozen=True)
class Recipe:
    """A named training: one algorithm on one env (the default ``--env``), its family's preset
    and the values that differ from it."""

    algo: str
    env: str
    source: str
    """Where its results are (a section of docs/RESULTS.md)."""
    learner: Mapping[str, Any] = field(default_factory=dict)
    """Learner config fields; ``goal_frame=True``: the env's goal-frame layout."""
    subgoal: Mapping[str, Any] = field(default_factory=dict)
    """Subgoal config fields (the SPEIS family)."""
    trainer: Mapping[str, Any] = field(default_factory=dict)
    """TrainerConfig fields."""
    run: Mapping[str, Any] = field(default_factory=dict)
    """RunOptions fields."""


_WIDE = {"hidden_sizes": (128, 128)}
_POLAMP_DEMOS = Recipe(
    "speis",
    "SafeNav/PolampLevel1-v0",
    "docs/RESULTS.md, seventeenth session: first at SR >= 70% / CR <= 5% at 110k, 170k, 140k "
    "(seeds 0, 1, 2), then at 20 of 28 later evaluations",
    learner={**_WIDE, "goal_frame": True, "n_step": 5, "alpha": 0.05},
    subgoal=_WIDE,
    trainer={"total_env_steps": 500_000, "collision_cost": 100.0, "learning_starts": 20_000},
    run={"demo_episodes": 500},
)
_NCMP_DEMOS = dataclasses.replace(  # a collision is stored as risk 1 (a certain violation)
    _POLAMP_DEMOS,
    algo="sac-ncmp",
    source="docs/RESULTS.md, ## sac-ncmp: the demonstration recipe's settings",
    subgoal={},
    trainer={**_POLAMP_DEMOS.trainer, "collision_cost": 1.0},
)
RECIPES: dict[str, Recipe] = {
    "point-goal/lagrangian": Recipe(
        "speis",
        "SafeNav/PointGoal-v0",
        "docs/RESULTS.md, fourteenth session: SR >= 70% / CR <= 5% at most evaluations from 230k "
        "(seed 0) / 190k (seed 1)",
        learner={
            **_WIDE,
            "goal_frame": True,
            "lambda_rule": "per_epoch",
            "lambda_lr": 0.1,
            "lambda_max": 1.5,
            "cost_aggregation": "mean",
            "n_step": 5,
        },
        subgoal=_WIDE,
        trainer={"total_env_steps": 500_000, "collision_cost": 100.0},
    ),
    "polamp-level1/demos": _POLAMP_DEMOS,
    "polamp-level2/demos": dataclasses.replace(
        _POLAMP_DEMOS,
        env="SafeNav/PolampLevel2-v0",
        source="docs/RESULTS.md, twentieth and twenty-first sessions: 94 / 0, 88 / 0 and 86 / 8 "
        "at 500k (seeds 0, 1, 2; SAC-Lag 92 / 2, 86 / 8, 62 / 2)",
        learner={**_POLAMP_DEMOS.learner, "entropy_target": 0.0},
        run={"demo_episodes": 500, "demo_speed": 2.0},
    ),
    "polamp-level1/sac-ncmp-demos": _NCMP_DEMOS,
    "polamp-level2/sac-ncmp-demos": dataclasses.replace(
        _NCMP_DEMOS,
        env="SafeNav/PolampLevel2-v0",
        run={"demo_episodes": 500, "demo_speed": 2.0},
    ),
}
"""Every recipe by name (``--preset <name>``)."""


def recipe_command(preset: str | None) -> tuple[str, str] | None:
    """(algorithm, env id) of the recipe called ``preset``; None for any other name."""
    recipe = RECIPES.get(preset or "")
    return None if recipe is None else (recipe.algo, recipe.env)


def preset_name(algo: str, env_id: str, preset: str | None) -> str | None:
    """The preset an algorithm uses on an env (None for SAC / SAC-Lag, which have none)."""
    if preset in RECIPES:
        if RECIPES[preset].algo != algo:
            raise ValueError(
                f"--preset {preset!r} is a recipe for {RECIPES[preset].algo}, not {algo!r}"
            )
        return preset
    if not check_algo(algo).uses_presets:
        if preset is not None:
            raise ValueError(
                f"--preset {preset!r} is for speis / speis-nosafety only, not algo {algo!r}"
            )
        return None
    name = preset or DEFAULT_PRESET[env_family(env_id)]
    if name not in SPEIS_PRESETS:
        valid = sorted([*SPEIS_PRESETS, *RECIPES])
        raise ValueError(f"unknown --preset {name!r}; valid: {', '.join(valid)}")
    return name


def learner_defaults(
    algo: str, env_id: str, preset: str | None, variant: str | None = None
) -> AnyConfig:
    """The learner config of ``algo`` on ``env_id`` (in ``variant``) under ``preset`` (see
    :func:`preset_name`)."""
    check_env(env_id)
    name = preset_name(algo, env_id, preset)
    if name in RECIPES:
        name = None if not check_algo(algo).uses_presets else DEFAULT_PRESET[env_family(env_id)]
    if name is not None:
        base = SPEIS_PRESETS[name].config
        assert isinstance(base, SPEISConfig)
        sub = dataclasses.replace(base.subgoal, hidden_sizes=CPU_SCALE["hidden_sizes"])
        return dataclasses.replace(
            base,
            subgoal=sub,
            limit_horizon=episode_limit(env_id, variant),
            safety=algo == "speis",
            **CPU_SCALE,
        )
    if algo == "cpo":
        return CPOConfig()
    if algo == "sac-lag":
        return SACLagConfig(limit_horizon=episode_limit(env_id, variant), **CPU_SCALE)
    if algo == "sac-ncmp":
        # the N-sample check needs POLAMP's one-step model; the MuJoCo tasks take their cost
        if env_family(env_id) == "polamp":
            return SACNCMPConfig(risk_signal="fraction", **CPU_SCALE)
        return SACNCMPConfig(risk_signal="env_cost", **CPU_SCALE)
    return SACConfig(**CPU_SCALE)


def train_defaults(
    algo: str, env_id: str, preset: str | None = None, variant: str | None = None
) -> Train[Any]:
    """Every default of a training of ``algo`` on ``env_id`` (in ``variant``) under ``preset``
    (a speis preset or a recipe)."""
    check_variant(env_id, variant)
    learner = learner_defaults(algo, env_id, preset, variant)
    on_policy = check_algo(algo).on_policy
    trainer = dataclasses.replace(
        ON_POLICY_TRAINER if on_policy else TRAINER, env_name=env_slug(env_id)
    )
    run = RunOptions(
        env=env_id,
        variant=variant,
        preset=preset_name(algo, env_id, preset),
        num_envs=ON_POLICY_NUM_ENVS if on_policy else NUM_ENVS,
        reward="dense" if on_policy and env_family(env_id) == "safety-gym" else None,
    )
    recipe = RECIPES.get(preset or "")
    if recipe is not None:
        fields = dict(recipe.learner)
        if fields.pop("goal_frame", False):
            fields["goal_frame"] = goal_frame_spec(env_id, variant)
        if recipe.subgoal:
            fields["subgoal"] = dataclasses.replace(learner.subgoal, **recipe.subgoal)  # type: ignore[union-attr]
        learner = dataclasses.replace(learner, **fields)
        trainer = dataclasses.replace(trainer, **recipe.trainer)
        run = dataclasses.replace(run, **recipe.run)
    return Train(learner=learner, trainer=trainer, run=run)
