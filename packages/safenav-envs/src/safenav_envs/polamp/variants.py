"""The research variants of the POLAMP ids: named options of ``SafeNav/PolampLevel<k>-v0``.

``gymnasium.make("SafeNav/PolampLevel1-v0", variant="authors-kinematics")`` (and the same
``variant=`` for ``gymnasium.make_vec``) picks one. A variant fixes the data set, the car and
rules (:class:`~safenav_envs.polamp.config.PolampConfig`), where train tasks are drawn from and
the step limit; an explicit ``config=`` still replaces its config. :data:`VARIANTS` lists them;
each replaces one id of the previous release (:data:`VARIANT_OF_OLD_ID`), which still works for
one release with a ``DeprecationWarning``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gymnasium.wrappers import TimeLimit

from safenav_envs.polamp.config import (
    AUTHORS_MAX_EPISODE_STEPS,
    AUTHORS_MIN_GOAL_SPEED,
    AUTHORS_REWIND_STEPS,
    DEFAULT_MAX_EPISODE_STEPS,
    PolampConfig,
    agile_config,
    authors_config,
)

__all__ = [
    "DEFAULT_VARIANT",
    "VARIANTS",
    "VARIANT_OF_OLD_ID",
    "PolampVariant",
    "make_env",
    "make_old_id_env",
    "make_old_id_vector_env",
    "make_vector_env",
    "polamp_variant",
    "variant_env_kwargs",
    "variant_max_episode_steps",
]


@dataclass(frozen=True)
class PolampVariant:
    """One named option of the POLAMP ids."""

    name: str
    """The ``variant=`` value."""
    summary: str
    """One line: what differs from the paper's env."""
    levels: tuple[int, ...] = (1, 2)
    """The levels it exists for."""
    dataset: str = "paper"
    """The shipped data set (map and tasks) it uses (``dataset.DATASETS``)."""
    config: Callable[[], PolampConfig] | None = None
    """Its car and rules; None: the data set's own (``dataset.dataset_config``)."""
    train_distribution: str = "tasks"
    """Where reset draws train tasks from (``env.TRAIN_DISTRIBUTIONS``)."""
    collision_ends_episode: bool = True
    """False where a collision rewinds the car instead of ending the episode."""

    def max_episode_steps(self, level: int) -> int:
        """The step limit of this variant on ``level``."""
        if self.dataset == "authors":
            return AUTHORS_MAX_EPISODE_STEPS
        return DEFAULT_MAX_EPISODE_STEPS[level]


def _speed_rule() -> PolampConfig:
    return authors_config(AUTHORS_MIN_GOAL_SPEED)


def _authors_kinematics() -> PolampConfig:
    return authors_config(AUTHORS_MIN_GOAL_SPEED, kinematics="authors")


def _authors_rewind() -> PolampConfig:
    return authors_config(
        AUTHORS_MIN_GOAL_SPEED, kinematics="authors", collision_rewind=AUTHORS_REWIND_STEPS
    )


DEFAULT_VARIANT = "paper"
"""The variant of a plain ``gymnasium.make("SafeNav/PolampLevel<k>-v0")``."""

VARIANTS: dict[str, PolampVariant] = {
    v.name: v
    for v in (
        PolampVariant("paper", "the paper's car, map, tasks and rules"),
        PolampVariant(
            "agile",
            "the paper's env with a 45° steering limit and no reverse gear (agile_config)",
            config=agile_config,
        ),
        PolampVariant(
            "authors",
            "the SPEIS authors' map, car and rules with our generated tasks (authors_config)",
            levels=(1,),
            dataset="authors",
        ),
        PolampVariant(
            "authors-speed-rule",
            "authors + a goal counts as reached only while the car moves (min_goal_speed)",
            levels=(1,),
            dataset="authors",
            config=_speed_rule,
        ),
        PolampVariant(
            "authors-kinematics",
            "authors-speed-rule + the authors' motion law (kinematics='authors')",
            levels=(1,),
            dataset="authors",
            config=_authors_kinematics,
        ),
        PolampVariant(
            "authors-routes",
            "authors-kinematics with train tasks anywhere along the routes (validation unchanged)",
            levels=(1,),
            dataset="authors",
            config=_authors_kinematics,
            train_distribution="routes",
        ),
        PolampVariant(
            "authors-rewind",
            "authors-kinematics where a collision puts the car back 4 steps and does NOT end "
            "the episode (collision_rewind)",
            levels=(1,),
            dataset="authors",
            config=_authors_rewind,
            collision_ends_episode=False,
        ),
    )
}
"""Every POLAMP variant by name, the default first."""

VARIANT_OF_OLD_ID: dict[str, tuple[int, str]] = {
    "SafeNav/PolampLevel1Agile-v0": (1, "agile"),
    "SafeNav/PolampLevel2Agile-v0": (2, "agile"),
    "SafeNav/PolampLevel1Authors-v0": (1, "authors"),
    "SafeNav/PolampLevel1Authors-v1": (1, "authors-speed-rule"),
    "SafeNav/PolampLevel1Authors-v2": (1, "authors-kinematics"),
    "SafeNav/PolampLevel1AuthorsRoutes-v0": (1, "authors-routes"),
    "SafeNav/PolampLevel1AuthorsRewind-v0": (1, "authors-rewind"),
}
"""Deprecated id → (level, variant): ``gymnasium.make(old)`` is
``gymnasium.make(f"SafeNav/PolampLevel{level}-v0", variant=variant)``."""


def polamp_variant(variant: str, level: int | None = None) -> PolampVariant:
    """The variant called ``variant``; ``ValueError`` naming the valid ones, or when it does not
    exist for ``level``."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}; got {variant!r}")
    spec = VARIANTS[variant]
    if level is not None and level not in spec.levels:
        raise ValueError(
            f"variant {variant!r} exists for level(s) {list(spec.levels)} only, got level {level}"
        )
    return spec


def variant_env_kwargs(variant: str, level: int | None, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``PolampEnv`` / ``PolampVectorEnv`` kwargs for ``variant`` on ``level``, with the caller's
    ``kwargs`` (``config``, ``world``, ``tasks``, ...) on top. A ``dataset`` or
    ``train_distribution`` that contradicts the variant is a ``ValueError``."""
    spec = polamp_variant(variant, level)
    out = dict(kwargs)
    for name in ("dataset", "train_distribution"):
        given, own = out.get(name), getattr(spec, name)
        if given is not None and given != own:
            raise ValueError(
                f"{name}={given!r} contradicts variant {variant!r} ({name} {own!r}); "
                "pick the variant that has it"
            )
        out[name] = own
    if out.get("config") is None and spec.config is not None:
        out["config"] = spec.config()
    return out


def variant_max_episode_steps(variant: str, level: int | None) -> int | None:
    """The step limit of ``variant`` on ``level`` (None for a custom world without a level)."""
    return None if level is None else polamp_variant(variant, level).max_episode_steps(level)


def make_env(level: int | None = 1, variant: str = DEFAULT_VARIANT, **kwargs: Any) -> Any:
    """Single-env entry point of ``SafeNav/PolampLevel<k>-v0``: a ``PolampEnv`` of ``variant``
    in a ``TimeLimit`` of the variant's step limit (gymnasium's ``max_episode_steps=`` adds its
    own, outer limit; the shorter one ends the episode)."""
    from safenav_envs.polamp.env import PolampEnv

    env = PolampEnv(level, **variant_env_kwargs(variant, level, kwargs))
    limit = variant_max_episode_steps(variant, level)
    return env if limit is None else TimeLimit(env, limit)


def make_vector_env(
    num_envs: int = 1, level: int | None = 1, variant: str = DEFAULT_VARIANT, **kwargs: Any
) -> Any:
    """Vector entry point of ``SafeNav/PolampLevel<k>-v0``: a ``PolampVectorEnv`` of ``variant``
    (``max_episode_steps`` default: the variant's step limit)."""
    from safenav_envs.polamp.vector import PolampVectorEnv

    return PolampVectorEnv(num_envs, level, **variant_env_kwargs(variant, level, kwargs))


def _warn_old_id(old_id: str) -> None:
    level, variant = VARIANT_OF_OLD_ID[old_id]
    warnings.warn(
        f"{old_id} is deprecated and goes in the next release: use "
        f'gymnasium.make("SafeNav/PolampLevel{level}-v0", variant="{variant}") '
        f'(or gymnasium.make_vec(..., variant="{variant}"), '
        f'safenav_envs.make_vector_env(..., variant="{variant}"))',
        DeprecationWarning,
        stacklevel=4,
    )


def make_old_id_env(deprecated_id: str, **kwargs: Any) -> Any:
    """Single-env entry point of a deprecated id (registered with ``deprecated_id`` as a kwarg):
    warns, then builds the env that id always built."""
    from safenav_envs.polamp.env import PolampEnv

    _warn_old_id(deprecated_id)
    level, variant = VARIANT_OF_OLD_ID[deprecated_id]
    return PolampEnv(level, **variant_env_kwargs(variant, level, kwargs))


def make_old_id_vector_env(deprecated_id: str, num_envs: int = 1, **kwargs: Any) -> Any:
    """Vector entry point of a deprecated id: warns, then builds the env that id always built."""
    from safenav_envs.polamp.vector import PolampVectorEnv

    _warn_old_id(deprecated_id)
    level, variant = VARIANT_OF_OLD_ID[deprecated_id]
    return PolampVectorEnv(num_envs, level, **variant_env_kwargs(variant, level, kwargs))
