"""Gymnasium registration of every SafeNav env id (lazy ``"module:Class"`` entry points).

:func:`register_envs` is called from ``safenav_envs/__init__.py``, so ``import safenav_envs``
registers every id; ``gymnasium.make("safenav_envs:SafeNav/...")`` (gymnasium's module-qualified
id) imports the package itself. (Gymnasium 1.x loads no plugin entry points, so the package
declares none.) Registration is idempotent and imports no env module: the env classes are
loaded only when an env is made.

Each half of the package owns one block below (``_polamp_specs`` and ``_mujoco_specs``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium

__all__ = ["EnvRegistration", "register_envs", "registered_ids"]


@dataclass(frozen=True)
class EnvRegistration:
    """Arguments of one ``gymnasium.register`` call."""

    id: str
    """Env id, ``"SafeNav/<Name>-v<version>"``."""
    entry_point: str
    """``"module:Class"`` of the single env."""
    vector_entry_point: str | None = None
    """``"module:Class"`` of the natively batched ``gymnasium.vector.VectorEnv`` (or None)."""
    max_episode_steps: int | None = None
    """Step limit (gymnasium's ``TimeLimit`` for single envs; passed as a kwarg to vector envs)."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """Constructor kwargs (both entry points receive them)."""


# ---------------------------------------------------------------- POLAMP block (POLAMP contributor)
def _polamp_specs() -> list[EnvRegistration]:
    """``SafeNav/PolampLevel<k>-v0`` (the paper's car), ``SafeNav/PolampLevel<k>Agile-v0``
    (the same with a 45° steering limit and no reverse gear, :func:`~safenav_envs.polamp.config.
    agile_config`), k = 1, 2, and ``SafeNav/PolampLevel1Authors-v0`` (the SPEIS authors' code:
    their map, car and rules with our own generated tasks, :func:`~safenav_envs.polamp.config.
    authors_config` and the ``"authors"`` data set), and its ``-v1``: the same plus the authors'
    rule that a goal counts as reached only while the car moves (``TaskConfig.min_goal_speed``),
    and its ``-v2``: v1 with their motion law too (``VehicleConfig.kinematics = "authors"``).
    ``SafeNav/PolampLevel1AuthorsRoutes-v0`` is ``-v2`` trained on its route tasks
    (``train_distribution="routes"``: start and goal anywhere along a route, crossings
    included); its validation tasks are v2's. ``SafeNav/PolampLevel1AuthorsRewind-v0`` is ``-v2``
    where a collision puts the car back 4 steps instead of ending the episode
    (``TaskConfig.collision_rewind``, the authors' "teleport back on collision")."""
    from safenav_envs.polamp.config import (
        AUTHORS_MAX_EPISODE_STEPS,
        AUTHORS_MIN_GOAL_SPEED,
        AUTHORS_REWIND_STEPS,
        DEFAULT_MAX_EPISODE_STEPS,
        agile_config,
        authors_config,
    )

    variants: dict[str, dict[str, Any]] = {"": {}, "Agile": {"config": agile_config()}}
    specs = [
        EnvRegistration(
            id=f"SafeNav/PolampLevel{level}{variant}-v0",
            entry_point="safenav_envs.polamp.env:PolampEnv",
            vector_entry_point="safenav_envs.polamp.vector:PolampVectorEnv",
            max_episode_steps=DEFAULT_MAX_EPISODE_STEPS[level],
            kwargs={"level": level, **extra},
        )
        for variant, extra in variants.items()
        for level in (1, 2)
    ]
    # v0: the data set's own config (authors_config()); v1: plus the authors' relabel speed rule;
    # v2: plus their motion law (the rear axle moves along θ + γ)
    authors_variants: dict[str, dict[str, Any]] = {
        "v0": {},
        "v1": {"config": authors_config(AUTHORS_MIN_GOAL_SPEED)},
        "v2": {"config": authors_config(AUTHORS_MIN_GOAL_SPEED, kinematics="authors")},
    }
    specs.extend(
        EnvRegistration(
            id=f"SafeNav/PolampLevel1Authors-{version}",
            entry_point="safenav_envs.polamp.env:PolampEnv",
            vector_entry_point="safenav_envs.polamp.vector:PolampVectorEnv",
            max_episode_steps=AUTHORS_MAX_EPISODE_STEPS,
            kwargs={"level": 1, "dataset": "authors", **extra},
        )
        for version, extra in authors_variants.items()
    )
    # two v2 variants: a collision puts the car back AUTHORS_REWIND_STEPS steps instead of
    # ending the episode (Rewind); train tasks drawn anywhere along the routes (Routes)
    v2_variants: dict[str, dict[str, Any]] = {
        "Rewind": {
            "config": authors_config(
                AUTHORS_MIN_GOAL_SPEED,
                kinematics="authors",
                collision_rewind=AUTHORS_REWIND_STEPS,
            )
        },
        "Routes": {**authors_variants["v2"], "train_distribution": "routes"},
    }
    specs.extend(
        EnvRegistration(
            id=f"SafeNav/PolampLevel1Authors{name}-v0",
            entry_point="safenav_envs.polamp.env:PolampEnv",
            vector_entry_point="safenav_envs.polamp.vector:PolampVectorEnv",
            max_episode_steps=AUTHORS_MAX_EPISODE_STEPS,
            kwargs={"level": 1, "dataset": "authors", **extra},
        )
        for name, extra in v2_variants.items()
    )
    return specs


# ---------------------------------------------------------------- MuJoCo block (MuJoCo contributor)
def _mujoco_specs() -> list[EnvRegistration]:
    # 600 = safenav_envs.safety_gym.env.DEFAULT_MAX_EPISODE_STEPS (a test checks they agree); not
    # imported here because that module imports mujoco.
    return [
        EnvRegistration(
            id=f"SafeNav/{robot.capitalize()}Goal-v0",
            entry_point="safenav_envs.safety_gym.env:SafetyGoalEnv",
            vector_entry_point="safenav_envs.safety_gym.vector:SafetyGoalVectorEnv",
            max_episode_steps=600,
            kwargs={"robot": robot},
        )
        for robot in ("point", "car", "doggo", "sweep")
    ]


# ----------------------------------------------------------------------------------------- shared
def registered_ids() -> list[str]:
    """Every env id this package registers."""
    return [spec.id for spec in (*_polamp_specs(), *_mujoco_specs())]


def register_envs() -> None:
    """Register every SafeNav id with gymnasium; ids already registered are left alone."""
    for spec in (*_polamp_specs(), *_mujoco_specs()):
        if spec.id in gymnasium.registry:
            continue
        gymnasium.register(
            id=spec.id,
            entry_point=spec.entry_point,
            vector_entry_point=spec.vector_entry_point,
            max_episode_steps=spec.max_episode_steps,
            kwargs=dict(spec.kwargs),
        )
