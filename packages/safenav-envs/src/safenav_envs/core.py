"""Pieces shared by every SafeNav environment: the sparse reward, info access, a 6-tuple wrapper and
the range check of the env configs.

The reward is the paper's sparse reward R = w_rᵀ [r_t, r_col] with w_r = (1, 100) (Section
"rewards and safety constraints"): −1 per step, −100 on a collision (which ends the episode) and
0 once the goal is reached. Cost is c = 1{l_min ≤ r_safety} and lives in ``info["cost"]``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "COLLISION_REWARD",
    "STEP_REWARD",
    "SUCCESS_REWARD",
    "GoalFrameLayout",
    "OwnStepLimitSpec",
    "SafetyGymnasiumStepWrapper",
    "check_finite_fields",
    "info_field",
    "sparse_reward",
]

STEP_REWARD: float = -1.0
"""Reward of a step that neither reaches the goal nor collides (paper: r_t = −1)."""
SUCCESS_REWARD: float = 0.0
"""Reward of the step that reaches the goal."""
COLLISION_REWARD: float = -100.0
"""Reward of a colliding step (paper: w_col · r_col = 100 · (−1)); the episode terminates."""


def check_finite_fields(obj: object, *names: str, allow_zero: bool = False) -> None:
    """Check that the fields ``names`` of the config ``obj`` are finite numbers > 0 (>= 0 with
    ``allow_zero``); a ``ValueError`` names the first one that is not (``Class.field``) and its
    value."""
    for name in names:
        value = getattr(obj, name)
        if not (
            isinstance(value, int | float)
            and math.isfinite(value)
            and (value >= 0 if allow_zero else value > 0)
        ):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(
                f"{type(obj).__name__}.{name} must be finite and {bound}, got {value!r}"
            )


def info_field(info: Any, key: str, n: int, *, default: Any = None) -> NDArray[Any]:
    """Read the per-transition field ``key`` of ``n`` transitions as an array of shape ``(n,)``.

    ``info`` may be any of the forms that reach a ``compute_reward``:

    * a dict of arrays (goal-her, gymnasium vector envs): ``info[key]`` of shape ``(n,)`` or a
      scalar;
    * a sequence or object array of dicts, one per transition (SB3's ``HerReplayBuffer``);
    * a single dict for one transition (a plain env step), broadcast to ``n``;
    * ``None`` (no info at all).

    A missing key gives ``default`` broadcast to ``n``; with ``default=None`` it raises
    ``KeyError``.
    A field whose length is neither 1 nor ``n`` raises ``ValueError``.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")

    def missing() -> NDArray[Any]:
        if default is None:
            raise KeyError(f"info has no field {key!r}")
        return np.full(n, default)

    if info is None:
        return missing()
    if isinstance(info, Mapping):
        if key not in info:
            return missing()
        value = np.asarray(info[key])
        if value.ndim == 0 or value.size == 1:
            return np.full(n, value.reshape(()).item())
        value = value.reshape(-1)
        if value.shape[0] != n:
            raise ValueError(f"info[{key!r}] has {value.shape[0]} entries, expected {n}")
        return value
    if isinstance(info, np.ndarray | Sequence) and not isinstance(info, str | bytes):
        items = list(np.asarray(info, dtype=object).reshape(-1))
        if len(items) == 1 and n != 1:
            items = items * n
        if len(items) != n:
            raise ValueError(f"info holds {len(items)} transitions, expected {n}")
        values = []
        for item in items:
            if not isinstance(item, Mapping):
                raise ValueError(f"info entries must be dicts, got {type(item).__name__}")
            if key in item:
                values.append(np.asarray(item[key]).reshape(()).item())
            elif default is None:
                raise KeyError(f"an info entry has no field {key!r}")
            else:
                values.append(default)
        return np.asarray(values)
    raise ValueError(f"info must be a dict, a sequence of dicts or None, got {type(info).__name__}")


def sparse_reward(success: ArrayLike, collision: ArrayLike) -> NDArray[np.float32]:
    """The paper's sparse reward: −100 where ``collision``, else 0 where ``success``, else −1.

    Collision wins over success (a colliding step that happens to end at the goal is a failure).
    Works elementwise on arrays of any shape; returns float32.
    """
    success_arr = np.asarray(success, dtype=bool)
    collision_arr = np.asarray(collision, dtype=bool)
    reward = np.where(
        collision_arr, COLLISION_REWARD, np.where(success_arr, SUCCESS_REWARD, STEP_REWARD)
    )
    return np.asarray(reward, dtype=np.float32)


class SafetyGymnasiumStepWrapper(gym.Wrapper[Any, Any, Any, Any]):
    """Opt-in wrapper whose ``step`` returns Safety-Gymnasium's 6-tuple.

    ``obs, reward, cost, terminated, truncated, info = env.step(action)`` with
    ``cost = float(info["cost"])``. ``reset`` is unchanged. Everything else in SafeNav keeps
    Gymnasium's 5-tuple (so gymnasium's own wrappers and checkers work); use this only at the
    boundary with code written for Safety-Gymnasium.
    """

    def step(  # type: ignore[override]
        self, action: Any
    ) -> tuple[Any, SupportsFloat, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "cost" not in info:
            raise KeyError("the wrapped env's info has no 'cost' field")
        return obs, reward, float(info["cost"]), terminated, truncated, info


@dataclass(frozen=True)
class GoalFrameLayout:
    """Where an env's position and heading live in its state vector (and so in its goal), as
    plain data: the fields of ``safe_sac.GoalFrameSpec``, which a learner builds from it with
    ``GoalFrameSpec(**layout.as_dict())`` to give the policy the goal in the agent's frame."""

    xy: tuple[int, int]
    """Indices of x and y in the state vector."""
    heading: tuple[int, ...] = ()
    """() no heading; (i,) an angle at index i (radians after ``heading_scale``); (i, j): cos θ
    at i and sin θ at j."""
    heading_scale: float = 1.0
    """Multiplies an angle entry to give radians (π for an angle stored as θ/π)."""
    offset_scale: float = 1.0
    """Multiplies the rotated goal offset (to bring it to O(1) for normalized positions)."""
    relative_heading: bool = False
    """Whether the features also hold (cos, sin) of θ_g − θ (needs a heading)."""
    axis_ratio: tuple[float, float] = (1.0, 1.0)
    """Multiplies the x and y differences before the rotation (x and y normalized by different
    lengths, a rectangular world); (1, 1) leaves them as they are."""

    def as_dict(self) -> dict[str, Any]:
        """The fields by name (the keyword arguments of ``safe_sac.GoalFrameSpec``)."""
        return asdict(self)


class OwnStepLimitSpec:
    """Mixin of the vector envs: the ``spec`` that ``gymnasium.make_vec`` gives them reports
    their own ``max_episode_steps`` (a variant's limit or the one passed to ``make_vec``), not
    the registered id's, so a trainer that reads ``envs.spec.max_episode_steps`` gets the limit
    the env truncates at."""

    _spec: EnvSpec | None = None

    @property
    def spec(self) -> EnvSpec | None:
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        limit = getattr(self, "max_episode_steps", None)
        if value is not None and value.max_episode_steps != limit:
            value = copy.deepcopy(value)
            value.max_episode_steps = limit
        self._spec = value
