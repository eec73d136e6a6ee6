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

__all__ = [
    "FAMILIES",
    "EnvRegistration",
    "deprecated_ids",
    "env_registration",
    "register_envs",
    "registered_ids",
]

FAMILIES = ("polamp", "safety-gym")
"""The env families: the POLAMP car and the Safety-Gym-style MuJoCo Goal tasks."""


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
    family: str = "polamp"
    """The env family (:data:`FAMILIES`)."""
    variants: tuple[str, ...] = ("paper",)
    """The values of its ``variant=`` option, the default first."""
    replaced_by: tuple[str, str] | None = None
    """For a deprecated id: the (id, variant) that replaces it."""


# ---------------------------------------------------------------- POLAMP block (POLAMP contributor)
def _polamp_specs() -> list[EnvRegistration]:
    """``SafeNav/PolampLevel<k>-v0``, k = 1, 2 (the paper's car), with the research variants as
    the ``variant=`` option (:mod:`safenav_envs.polamp.variants`). Their step limit follows the
    variant, so the entry points apply it and the spec has none (the vector env's spec reports
    its own)."""
    from safenav_envs.polamp.variants import VARIANTS

    return [
        EnvRegistration(
            id=f"SafeNav/PolampLevel{level}-v0",
            entry_point="safenav_envs.polamp.variants:make_env",
            vector_entry_point="safenav_envs.polamp.variants:make_vector_env",
            kwargs={"level": level},
            family="polamp",
            variants=tuple(name for name, v in VARIANTS.items() if level in v.levels),
        )
        for level in (1, 2)
    ]


def _polamp_deprecated_specs() -> list[EnvRegistration]:
    """The ids of the previous release, one per variant (:data:`~safenav_envs.polamp.variants.
    VARIANT_OF_OLD_ID`): registered as they were, with the step limit in the spec, and warning."""
    from safenav_envs.polamp.variants import VARIANT_OF_OLD_ID, variant_max_episode_steps

    return [
        EnvRegistration(
            id=old_id,
            entry_point="safenav_envs.polamp.variants:make_old_id_env",
            vector_entry_point="safenav_envs.polamp.variants:make_old_id_vector_env",
            max_episode_steps=variant_max_episode_steps(variant, level),
            kwargs={"deprecated_id": old_id},
            family="polamp",
            replaced_by=(f"SafeNav/PolampLevel{level}-v0", variant),
        )
        for old_id, (level, variant) in VARIANT_OF_OLD_ID.items()
    ]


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
            family="safety-gym",
        )
        for robot in ("point", "car", "doggo", "sweep")
    ]


# ----------------------------------------------------------------------------------------- shared
def _all_specs() -> list[EnvRegistration]:
    return [*_polamp_specs(), *_mujoco_specs(), *_polamp_deprecated_specs()]


def registered_ids() -> list[str]:
    """Every current env id this package registers (the deprecated ones are in
    :func:`deprecated_ids`)."""
    return [spec.id for spec in _all_specs() if spec.replaced_by is None]


def deprecated_ids() -> dict[str, tuple[str, str]]:
    """Deprecated id → (id, variant) that replaces it: ``gymnasium.make(old)`` behaves as
    ``gymnasium.make(id, variant=variant)`` and warns (``DeprecationWarning``)."""
    return {spec.id: spec.replaced_by for spec in _all_specs() if spec.replaced_by is not None}


def env_registration(env_id: str) -> EnvRegistration:
    """The registration of a SafeNav id (current or deprecated); ``ValueError`` naming the
    current ids otherwise."""
    for spec in _all_specs():
        if spec.id == env_id:
            return spec
    raise ValueError(f"unknown env id {env_id!r}; valid: {', '.join(registered_ids())}")


def register_envs() -> None:
    """Register every SafeNav id with gymnasium; ids already registered are left alone."""
    for spec in _all_specs():
        if spec.id in gymnasium.registry:
            continue
        gymnasium.register(
            id=spec.id,
            entry_point=spec.entry_point,
            vector_entry_point=spec.vector_entry_point,
            max_episode_steps=spec.max_episode_steps,
            kwargs=dict(spec.kwargs),
        )
