"""Episode-structured, cost-aware hindsight replay buffer.

Storage layout
--------------
All data lives in one ring of ``capacity`` *rows*. An episode of ``T`` steps occupies ``T + 1``
contiguous rows: row ``k < T`` holds the observation ``s_k`` and the step data of the transition
``(s_k, a_k, r_k, c_k, s_{k+1})``; row ``T`` holds only the final observation ``s_T``. So ``next_obs``
is never stored twice, and the next observation of a transition row ``r`` is simply row ``r + 1``.
Episodes never straddle the end of the ring: when the next episode does not fit before the end,
writing wraps to row 0 and the rows left at the end stay unused until the ring comes round again.

Episodes are added whole (:meth:`HerReplayBuffer.add_episode`), once they have ended, overwriting
the *oldest whole episodes*: an episode is either fully stored and sampleable, or gone. Running
episodes are staged by whoever collects them (``safe_sac.collector`` for the trainer).

The desired goal is stored once per episode, in a small episode table.
"""

from __future__ import annotations

import json
import zipfile
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from goal_her.npz_check import MemberHeader, check_members, inspect_npz

__all__ = [
    "Batch",
    "ComputeReward",
    "ComputeTerminated",
    "HerReplayBuffer",
    "RelabelFractions",
]

FloatArray = NDArray[np.float32]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_FORMAT = "goal-her/replay-buffer"
# Bits of the per-row flags byte.
_TERMINATED, _TRUNCATED, _COLLISION, _TRANSITION = 1, 2, 4, 8
_FORMAT_VERSION = 2
"""2: no staging arrays and no ``n_envs`` (1: with them; read when nothing was staged)."""
_MAX_METADATA_BYTES = 1 << 24
"""Largest metadata member of a saved buffer (it lists the live episode slots)."""
_MAX_ROWS = 1 << 40
_META_RANGES: dict[str, tuple[int, int]] = {
    "capacity": (2, _MAX_ROWS),
    "obs_dim": (1, 1 << 20),
    "action_dim": (1, 1 << 20),
    "goal_dim": (0, 1 << 20),
    "max_episode_steps": (1, _MAX_ROWS),
    "head": (0, _MAX_ROWS),
    "wrap_end": (0, _MAX_ROWS),
    "n_rows": (0, _MAX_ROWS),
    "n_transitions": (0, _MAX_ROWS),
}
"""Integer metadata of a saved buffer and their ranges (checked before anything is allocated)."""


class ComputeReward(Protocol):
    """Batched reward of reaching ``achieved_goal`` (the goal layout of ``s_{t+1}``) when the goal
    is ``desired_goal``; GoalEnv's ``compute_reward``. ``info`` holds ``"cost"`` (float32) and
    ``"collision"`` (bool) arrays of the same batch size."""

    def __call__(
        self, achieved_goal: FloatArray, desired_goal: FloatArray, info: dict[str, Any]
    ) -> ArrayLike: ...


class ComputeTerminated(Protocol):
    """Batched termination flag for the same arguments as :class:`ComputeReward`."""

    def __call__(
        self, achieved_goal: FloatArray, desired_goal: FloatArray, info: dict[str, Any]
    ) -> ArrayLike: ...


@dataclass(frozen=True)
class RelabelFractions:
    """Which goal each sampled transition is trained with (HER relabelling).

    ``original``: the episode's own desired goal; ``random``: the state of a uniformly drawn stored
    state; ``future``: a state of the same episode strictly after the transition (``s_{t+k}``, k ≥ 1).
    The three fractions must be non-negative and sum to 1. Defaults follow the SPEIS authors' code.
    """

    original: float = 0.2
    random: float = 0.4
    future: float = 0.4

    def __post_init__(self) -> None:
        for name in ("original", "random", "future"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
                raise ValueError(
                    f"RelabelFractions.{name} must be a finite number >= 0, got {value!r}"
                )
        total = self.original + self.random + self.future
        if abs(total - 1.0) > 1e-6:
            raise ValueError(
                "RelabelFractions must sum to 1, got "
                f"original={self.original} + random={self.random} + future={self.future} = {total}"
            )


@dataclass(frozen=True)
class Episode:
    """One stored whole episode of T steps, as it was added (rewards and costs not relabelled)."""

    obs: FloatArray
    """(T + 1, obs_dim) observations s_0 … s_T."""
    action: FloatArray
    """(T, action_dim) actions."""
    reward: FloatArray
    """(T,) rewards for the episode's own goal."""
    cost: FloatArray
    """(T,) costs."""
    terminated: BoolArray
    """(T,) true terminal (only the last step can be)."""
    truncated: BoolArray
    """(T,) cut by a time limit (only the last step can be)."""
    collision: BoolArray
    """(T,) collision flags."""
    goal: FloatArray
    """(goal_dim,) the episode's desired goal (empty without goals)."""

    def __len__(self) -> int:
        return int(self.reward.shape[0])


@dataclass(frozen=True)
class Batch:
    """A batch of transitions with (possibly relabelled) goals. Arrays have leading size ``B``."""

    obs: FloatArray
    """(B, obs_dim) observation s_t."""
    action: FloatArray
    """(B, action_dim) action a_t."""
    reward: FloatArray
    """(B,) reward, recomputed for the goal below."""
    cost: FloatArray
    """(B,) safety cost c_t (a property of the state: kept through relabelling)."""
    next_obs: FloatArray
    """(B, obs_dim) observation s_{t+1}."""
    goal: FloatArray
    """(B, goal_dim) goal the transition is trained with."""
    terminated: BoolArray
    """(B,) true terminal (goal reached for this goal, or a collision that ended its episode): do
    not bootstrap."""
    truncated: BoolArray
    """(B,) the episode was cut by a time limit here (still bootstraps)."""
    discount: FloatArray | None = None
    """(B,) the factor of the bootstrapped value at ``next_obs``: γ^m for an m-step return
    (``sample(n_step=n)``, m ≤ n); None for one-step transitions (the learner's γ)."""

    def __len__(self) -> int:
        return int(self.reward.shape[0])


def _check_array(
    name: str,
    value: ArrayLike,
    shape: tuple[int, ...],
    *,
    kind: str = "float",
) -> NDArray[Any]:
    """Validate shape, dtype and finiteness; return a float32 or bool array."""
    arr = np.asarray(value)
    if kind == "float":
        if arr.dtype == np.bool_ or not (
            np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
        ):
            raise ValueError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    else:
        if not (arr.dtype == np.bool_ or np.issubdtype(arr.dtype, np.integer)):
            raise ValueError(f"{name} must be boolean, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if kind == "float":
        out = arr.astype(np.float32, copy=False)
        if not np.all(np.isfinite(out)):
            bad = np.argwhere(~np.isfinite(out))[0]
            raise ValueError(
                f"{name} contains NaN or inf (first at index {tuple(int(i) for i in bad)})"
            )
        return out
    if np.issubdtype(arr.dtype, np.integer) and not np.all((arr == 0) | (arr == 1)):
        raise ValueError(f"{name} must be 0/1 or bool, got values outside {{0, 1}}")
    return arr.astype(np.bool_, copy=False)


def _positive_int(name: str, value: object, *, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


class HerReplayBuffer:
    """Replay buffer for goal-conditioned, cost-constrained off-policy RL with hindsight relabelling.

    Args:
        capacity: rows of storage, i.e. stored observations. An episode of T steps uses T + 1 rows.
        obs_dim: size of the observation vector.
        action_dim: size of the action vector.
        goal_dim: size of the goal vector; defaults to ``obs_dim`` (goals in state space, where the
            achieved goal of a state is the state itself). ``0`` for tasks without goals.
        max_episode_steps: longest episode :meth:`add_episode` accepts (an episode of T steps
            needs T + 1 rows: the capacity must hold at least one of this length).
        compute_reward: batched reward for relabelled goals (GoalEnv signature); required unless
            all goals are the original ones (``relabel.original == 1``).
        compute_terminated: batched termination for relabelled goals; same requirement.
        relabel: goal relabelling fractions.
        achieved_goal_fn: maps a (n, obs_dim) float32 array of states to their (n, goal_dim)
            achieved goals. Default: identity when ``goal_dim == obs_dim``. Needed otherwise
            (unless ``goal_dim == 0``); it must be a pure, batched function.

    A collision transition (``collision=True`` when added) keeps its stored reward and its stored
    termination, whatever goal it is relabelled with: terminal where collisions end the episode,
    bootstrapped where the env goes on after one (a POLAMP env with ``collision_rewind``).
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        action_dim: int,
        *,
        goal_dim: int | None = None,
        max_episode_steps: int = 1000,
        compute_reward: ComputeReward | None = None,
        compute_terminated: ComputeTerminated | None = None,
        relabel: RelabelFractions | None = None,
        achieved_goal_fn: Callable[[FloatArray], FloatArray] | None = None,
    ) -> None:
        self.capacity = _positive_int("capacity", capacity, minimum=2)
        self.obs_dim = _positive_int("obs_dim", obs_dim)
        self.action_dim = _positive_int("action_dim", action_dim)
        self.goal_dim = (
            self.obs_dim if goal_dim is None else _positive_int("goal_dim", goal_dim, minimum=0)
        )
        self.max_episode_steps = _positive_int("max_episode_steps", max_episode_steps)
        if self.max_episode_steps + 1 > self.capacity:
            raise ValueError(
                f"capacity ({self.capacity}) must hold at least one whole episode of "
                f"max_episode_steps + 1 = {self.max_episode_steps + 1} rows"
            )
        self.relabel = relabel if relabel is not None else RelabelFractions()
        if not isinstance(self.relabel, RelabelFractions):
            raise ValueError(
                f"relabel must be a RelabelFractions, got {type(self.relabel).__name__}"
            )
        if self.goal_dim == 0 and self.relabel.original != 1.0:
            raise ValueError(
                f"goal_dim is 0 (no goals), so relabel must be RelabelFractions(1, 0, 0), got {self.relabel}"
            )
        relabels = self.relabel.original < 1.0
        if relabels and (compute_reward is None or compute_terminated is None):
            raise ValueError(
                "compute_reward and compute_terminated are required when goals are relabelled "
                f"(relabel={self.relabel}); pass the env's batched functions"
            )
        self.compute_reward = compute_reward
        self.compute_terminated = compute_terminated
        if achieved_goal_fn is None and self.goal_dim not in (0, self.obs_dim):
            raise ValueError(
                f"goal_dim ({self.goal_dim}) differs from obs_dim ({self.obs_dim}): "
                "pass achieved_goal_fn mapping states to goals"
            )
        self.achieved_goal_fn = achieved_goal_fn

        rows = self.capacity
        # Ring storage: one row per stored observation.
        self._obs = np.zeros((rows, self.obs_dim), np.float32)
        # Step data that a sample reads together sits together (one gather, one cache line):
        # columns action | reward | cost, and one byte of flags.
        self._step = np.zeros((rows, self.action_dim + 2), np.float32)
        self._flags = np.zeros(
            rows, np.uint8
        )  # _TERMINATED | _TRUNCATED | _COLLISION | _TRANSITION
        self._row_episode = np.full(rows, -1, np.int32)  # slot in the episode table, -1 = unused
        # Episode table (grows on demand; slots are reused after an episode is overwritten).
        self._ep_start = np.zeros(0, np.int64)
        self._ep_len = np.zeros(0, np.int64)  # number of transitions T
        self._ep_goal = np.zeros((0, self.goal_dim), np.float32)
        self._free_slots: list[int] = []
        self._live: deque[int] = deque()  # live episode slots, oldest first
        self._head = 0  # next row to write
        self._wrap_end = rows  # end of the used region before the last wrap
        self._n_rows = 0
        self._n_transitions = 0

    def episodes(self) -> Iterator[Episode]:
        """The stored whole episodes, oldest first, as copies (for inspecting what was
        collected, e.g. how many episodes reached their goal)."""
        a = self.action_dim
        for slot in list(self._live):
            start, steps = int(self._ep_start[slot]), int(self._ep_len[slot])
            rows = slice(start, start + steps)
            flags = self._flags[rows]
            yield Episode(
                obs=self._obs[start : start + steps + 1].copy(),
                action=self._step[rows, :a].copy(),
                reward=self._step[rows, a].copy(),
                cost=self._step[rows, a + 1].copy(),
                terminated=(flags & _TERMINATED) != 0,
                truncated=(flags & _TRUNCATED) != 0,
                collision=(flags & _COLLISION) != 0,
                goal=self._ep_goal[slot].copy(),
            )

    # ------------------------------------------------------------------ sizes
    def __len__(self) -> int:
        """Number of sampleable transitions (in committed, whole episodes)."""
        return self._n_transitions

    @property
    def num_states(self) -> int:
        """Number of stored states (observation rows of committed episodes)."""
        return self._n_rows

    @property
    def num_episodes(self) -> int:
        """Number of committed episodes currently stored."""
        return len(self._live)

    @property
    def nbytes(self) -> int:
        """Bytes held by all arrays of the buffer (storage and episode table)."""
        return sum(int(a.nbytes) for a in self._arrays().values())

    # ------------------------------------------------------------------ adding
    def add_episode(
        self,
        obs: ArrayLike,
        action: ArrayLike,
        reward: ArrayLike,
        cost: ArrayLike,
        terminated: ArrayLike,
        truncated: ArrayLike,
        desired_goal: ArrayLike | None = None,
        *,
        collision: ArrayLike | None = None,
    ) -> None:
        """Add a whole episode of T steps: ``obs`` has T + 1 rows, the step arrays T.

        Only the last step may be terminated or truncated (or neither, for an episode cut short,
        which then bootstraps like a truncation)."""
        obs_arr = np.asarray(obs)
        if obs_arr.ndim != 2 or obs_arr.shape[0] < 2:
            raise ValueError(
                f"obs must have shape (T + 1, {self.obs_dim}) with T >= 1, got {obs_arr.shape}"
            )
        steps = obs_arr.shape[0] - 1
        if steps > self.max_episode_steps:
            raise ValueError(
                f"episode of {steps} steps is longer than max_episode_steps="
                f"{self.max_episode_steps}"
            )
        if steps + 1 > self.capacity:
            raise ValueError(
                f"episode of {steps} steps needs {steps + 1} rows, more than capacity {self.capacity}"
            )
        obs_ = _check_array("obs", obs_arr, (steps + 1, self.obs_dim))
        action_ = _check_array("action", action, (steps, self.action_dim))
        reward_ = _check_array("reward", reward, (steps,))
        cost_ = _check_array("cost", cost, (steps,))
        terminated_ = _check_array("terminated", terminated, (steps,), kind="bool")
        truncated_ = _check_array("truncated", truncated, (steps,), kind="bool")
        if desired_goal is None:
            if self.goal_dim != 0:
                raise ValueError(f"desired_goal is required (goal_dim={self.goal_dim})")
            desired_goal = np.zeros(0, np.float32)
        goal_ = _check_array("desired_goal", desired_goal, (self.goal_dim,))
        collision_ = (
            np.zeros(steps, np.bool_)
            if collision is None
            else _check_array("collision", collision, (steps,), kind="bool")
        )
        early = np.flatnonzero((terminated_ | truncated_)[:-1])
        if early.size:
            raise ValueError(
                f"episode boundary mismatch: terminated/truncated is set at step {int(early[0])} "
                f"before the last step {steps - 1}; add each episode separately"
            )
        self._commit(obs_, action_, reward_, cost_, terminated_, truncated_, collision_, goal_)

    def _new_slot(self) -> int:
        if self._free_slots:
            return self._free_slots.pop()
        old = self._ep_start.shape[0]
        new = max(16, 2 * old)
        self._ep_start = np.concatenate([self._ep_start, np.zeros(new - old, np.int64)])
        self._ep_len = np.concatenate([self._ep_len, np.zeros(new - old, np.int64)])
        self._ep_goal = np.concatenate(
            [self._ep_goal, np.zeros((new - old, self.goal_dim), np.float32)]
        )
        self._free_slots.extend(range(new - 1, old, -1))
        return old

    def _drop_oldest(self) -> None:
        slot = self._live.popleft()
        start, steps = int(self._ep_start[slot]), int(self._ep_len[slot])
        self._row_episode[start : start + steps + 1] = -1
        self._flags[start : start + steps + 1] = 0
        self._n_rows -= steps + 1
        self._n_transitions -= steps
        self._free_slots.append(slot)

    def _commit(
        self,
        obs: FloatArray,
        action: FloatArray,
        reward: FloatArray,
        cost: FloatArray,
        terminated: BoolArray,
        truncated: BoolArray,
        collision: BoolArray,
        goal: FloatArray,
    ) -> None:
        """Write one whole episode into the ring, dropping the oldest whole episodes in its way."""
        steps = action.shape[0]
        rows = steps + 1
        start = self._head
        if start + rows > self.capacity:
            # Wrap: every live episode after the head is older than those before it; drop them.
            while self._live and int(self._ep_start[self._live[0]]) >= start:
                self._drop_oldest()
            self._wrap_end = start
            start = 0
        end = start + rows
        while self._live:
            oldest_start = int(self._ep_start[self._live[0]])
            oldest_end = oldest_start + int(self._ep_len[self._live[0]]) + 1
            if oldest_start < end and oldest_end > start:
                self._drop_oldest()
            else:
                break
        slot = self._new_slot()
        self._obs[start:end] = obs
        a = self.action_dim
        self._step[start : end - 1, :a] = action
        self._step[start : end - 1, a] = reward
        self._step[start : end - 1, a + 1] = cost
        self._flags[start : end - 1] = (
            _TRANSITION
            | np.where(terminated, _TERMINATED, 0)
            | np.where(truncated, _TRUNCATED, 0)
            | np.where(collision, _COLLISION, 0)
        ).astype(np.uint8)
        self._flags[end - 1] = 0
        self._row_episode[start:end] = slot
        self._ep_start[slot] = start
        self._ep_len[slot] = steps
        self._ep_goal[slot] = goal
        self._live.append(slot)
        self._n_rows += rows
        self._n_transitions += steps
        self._head = end
        if end > self._wrap_end:
            self._wrap_end = end

    # ------------------------------------------------------------------ sampling
    def _spans(self) -> tuple[int, int, int]:
        """The live rows as up to two ring spans: [a, b) and [0, c). Returns (a, b, c)."""
        if not self._live:
            return 0, 0, 0
        oldest = int(self._ep_start[self._live[0]])
        if oldest < self._head:
            return oldest, self._head, 0
        return oldest, self._wrap_end, self._head

    def _uniform_rows(self, n: int, rng: np.random.Generator, *, transitions: bool) -> IntArray:
        """``n`` rows drawn uniformly over live states (or live transition rows), O(n) expected."""
        a, b, c = self._spans()
        first = b - a
        total = first + c
        out = np.empty(n, np.int64)
        filled = 0
        while filled < n:
            # Oversample a little; rejection only removes final-observation rows.
            want = n - filled
            draw = rng.integers(0, total, size=want + want // 4 + 8)
            rows = np.where(draw < first, a + draw, draw - first)
            if transitions:
                rows = rows[(self._flags[rows] & _TRANSITION) != 0]
            take = min(want, rows.shape[0])
            out[filled : filled + take] = rows[:take]
            filled += take
        return out

    def _achieved(self, rows: IntArray) -> FloatArray:
        if self.goal_dim == 0:
            return np.zeros((rows.shape[0], 0), np.float32)
        states = np.take(self._obs, rows, axis=0)
        if self.achieved_goal_fn is None:
            return states
        goals = np.asarray(self.achieved_goal_fn(states), np.float32)
        if goals.shape != (rows.shape[0], self.goal_dim):
            raise ValueError(
                f"achieved_goal_fn returned shape {goals.shape}, expected {(rows.shape[0], self.goal_dim)}"
            )
        return goals

    def sample(
        self,
        batch_size: int,
        rng: np.random.Generator,
        *,
        n_step: int = 1,
        gamma: float | None = None,
    ) -> Batch:
        """Sample ``batch_size`` transitions uniformly (with replacement) and relabel their goals.

        Fully vectorized and O(batch_size · n_step). Reward and termination are recomputed for the
        final goal of every sampled transition with ``compute_reward``/``compute_terminated``;
        cost is kept; collision transitions keep their stored reward and termination.

        With ``n_step`` > 1 (and the discount ``gamma``) each sample is an n-step return for its
        (relabelled) goal: ``reward`` = Σ_k γ^k r_{t+k} and ``cost`` = Σ_k γ^k c_{t+k} over the
        steps k < n up to and including the first terminal step or the episode's last step,
        ``next_obs`` is the state after the last summed step, ``terminated``/``truncated`` are
        that step's, and ``discount`` = γ^m for m summed steps. The rewards along the way come
        from the behaviour that was stored (an off-policy n-step return, uncorrected). The same
        ``rng`` draws exactly the same transitions and goals for every ``n_step``.
        """
        batch_size = _positive_int("batch_size", batch_size)
        n_step = _positive_int("n_step", n_step)
        if n_step > 1 and (
            gamma is None
            or isinstance(gamma, bool)
            or not (isinstance(gamma, int | float) and 0.0 < gamma <= 1.0)
        ):
            raise ValueError(f"gamma must be in (0, 1] for n_step > 1, got {gamma!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if self._n_transitions == 0:
            raise ValueError("cannot sample from an empty buffer (no whole episode stored yet)")
        if batch_size > self._n_transitions:
            raise ValueError(
                f"batch_size {batch_size} is larger than the {self._n_transitions} stored transitions"
            )
        rows = self._uniform_rows(batch_size, rng, transitions=True)
        slots = self._row_episode[rows]
        # np.take is markedly faster than fancy indexing for row gathers of 2-D arrays.
        obs = np.take(self._obs, rows, axis=0)
        step = np.take(self._step, rows, axis=0)
        a = self.action_dim
        goal = np.take(self._ep_goal, slots, axis=0)
        if self.relabel.original < 1.0:
            u = rng.random(batch_size)
            future = np.flatnonzero(
                (u >= self.relabel.random) & (u < self.relabel.random + self.relabel.future)
            )
            random = np.flatnonzero(u < self.relabel.random)
            # Future: a row strictly after the transition, up to the episode's final observation.
            now = rows[future]
            span = self._ep_start[slots[future]] + self._ep_len[slots[future]] - now  # >= 1
            offsets = np.minimum((rng.random(future.shape[0]) * span).astype(np.int64), span - 1)
            goal[future] = self._achieved(now + 1 + offsets)
            if random.shape[0]:
                goal[random] = self._achieved(
                    self._uniform_rows(random.shape[0], rng, transitions=False)
                )
        discount: FloatArray | None = None  # one step: the learner's own γ
        if n_step == 1:
            reward, terminated, cost, flags = self._step_outcome(rows, goal, step)
            truncated = ((flags & _TRUNCATED) != 0) & ~terminated
            last = rows
        else:
            reward, cost, terminated, truncated, last, discount = self._n_step_outcome(
                rows, slots, goal, step, n_step, np.float32(gamma)
            )
        return Batch(
            obs=obs,
            action=step[:, :a],
            reward=reward,
            cost=cost,
            next_obs=np.take(self._obs, last + 1, axis=0),
            goal=goal,
            terminated=terminated,
            truncated=truncated,
            discount=discount,
        )

    def _n_step_outcome(
        self,
        rows: IntArray,
        slots: NDArray[np.int32],
        goal: FloatArray,
        step: FloatArray,
        n_step: int,
        g: np.float32,
    ) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray, IntArray, FloatArray]:
        """(reward, cost, terminated, truncated, last summed row, γ^m) of n-step returns from
        ``rows`` (whose step data is ``step``) for goals ``goal`` (see :meth:`sample`)."""
        n = rows.shape[0]
        end = self._ep_start[slots] + self._ep_len[slots]  # row of each episode's final state
        reward = np.zeros(n, np.float32)
        cost = np.zeros(n, np.float32)
        discount = np.ones(n, np.float32)
        terminated = np.zeros(n, np.bool_)
        truncated = np.zeros(n, np.bool_)
        last = rows.copy()  # the last summed transition row
        active = np.arange(n)
        for k in range(n_step):
            if k:  # go on where the previous step neither ended nor reached the episode's end
                active = active[~terminated[active] & (last[active] + 1 < end[active])]
                if active.shape[0] == 0:
                    break
                last[active] += 1
            rows_k = last[active]
            step_k = step if k == 0 else np.take(self._step, rows_k, axis=0)
            r, term, c, flags = self._step_outcome(rows_k, goal[active], step_k)
            reward[active] += discount[active] * r
            cost[active] += discount[active] * c
            discount[active] *= g
            terminated[active] = term
            truncated[active] = ((flags & _TRUNCATED) != 0) & ~term
        return reward, cost, terminated, truncated, last, discount

    def _step_outcome(
        self, rows: IntArray, goal: FloatArray, step: FloatArray
    ) -> tuple[FloatArray, BoolArray, FloatArray, NDArray[np.uint8]]:
        """(reward, terminated, cost, flags) of the transitions at ``rows`` (their step data
        ``step``, already gathered) for goals ``goal``: reward and termination recomputed for the
        goal (a collision keeps its stored ones)."""
        n = rows.shape[0]
        flags = self._flags[rows]
        a = self.action_dim
        stored_reward, cost = step[:, a], step[:, a + 1]
        if self.compute_reward is not None and self.compute_terminated is not None:
            achieved = (
                np.take(self._obs, rows + 1, axis=0)
                if self.achieved_goal_fn is None
                else self._achieved(rows + 1)
            )
            collision = (flags & _COLLISION) != 0
            info = {"cost": cost, "collision": collision}
            reward = self._user_output(
                "compute_reward", self.compute_reward(achieved, goal, info), n
            )
            terminated = self._user_output(
                "compute_terminated", self.compute_terminated(achieved, goal, info), n
            ).astype(np.bool_)
            # a collision keeps what the env said: its reward, and whether it ended the episode
            reward = np.where(collision, stored_reward, reward).astype(np.float32)
            terminated = np.where(collision, (flags & _TERMINATED) != 0, terminated)
        else:
            reward, terminated = stored_reward, (flags & _TERMINATED) != 0
        return reward, terminated, cost, flags

    @staticmethod
    def _user_output(name: str, value: ArrayLike, n: int) -> NDArray[Any]:
        """Validate what a user's batched function returned: n finite values ((n,) or (n, 1))."""
        arr = np.asarray(value)
        if arr.size != n or arr.ndim > 2:
            raise ValueError(f"{name} must return an array of shape ({n},), got {arr.shape}")
        arr = arr.reshape(n)
        if arr.dtype == np.bool_:
            return arr
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} returned NaN or inf")
        return arr.astype(np.float32)

    def sample_states(self, n: int, rng: np.random.Generator) -> FloatArray:
        """``n`` stored states, uniform over all stored states, in goal layout (subgoal candidates)."""
        n = _positive_int("n", n)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if self._n_rows == 0:
            raise ValueError(
                "cannot sample states from an empty buffer (no whole episode stored yet)"
            )
        return self._achieved(self._uniform_rows(n, rng, transitions=False))

    # ------------------------------------------------------------------ persistence
    def _arrays(self) -> dict[str, NDArray[Any]]:
        return {
            "obs": self._obs,
            "step": self._step,
            "flags": self._flags,
            "row_episode": self._row_episode,
            "ep_start": self._ep_start,
            "ep_len": self._ep_len,
            "ep_goal": self._ep_goal,
        }

    def _metadata(self) -> dict[str, Any]:
        return {
            "format": _FORMAT,
            "version": _FORMAT_VERSION,
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "goal_dim": self.goal_dim,
            "max_episode_steps": self.max_episode_steps,
            "relabel": [self.relabel.original, self.relabel.random, self.relabel.future],
            "head": self._head,
            "wrap_end": self._wrap_end,
            "n_rows": self._n_rows,
            "n_transitions": self._n_transitions,
            "live": list(self._live),
            "free_slots": list(self._free_slots),
        }

    def save(self, path: str | Path, *, label: str | None = None) -> None:
        """Save everything to one ``.npz`` file, without pickle.

        ``label``: free text kept in the metadata (e.g. the env and algorithm that collected
        the data), for ``load(..., expect={"label": ...})``."""
        meta = np.array(json.dumps({**self._metadata(), "label": label}))
        with open(path, "wb") as f:  # a file object keeps numpy from appending ".npz"
            np.savez(f, __metadata__=meta, **self._arrays())  # type: ignore[arg-type]

    @staticmethod
    def _array_specs(
        meta: Mapping[str, int], n_slots: int
    ) -> dict[str, tuple[np.dtype[Any], tuple[int, ...]]]:
        """Dtype and shape of every array of a saved buffer, from its metadata alone (what
        :meth:`_arrays` holds), so a file can be checked before anything is allocated."""
        rows, d, a, g = meta["capacity"], meta["obs_dim"], meta["action_dim"], meta["goal_dim"]
        f4, u1, i4, i8, b1 = (np.dtype(t) for t in ("float32", "uint8", "int32", "int64", "bool"))
        specs: dict[str, tuple[np.dtype[Any], tuple[int, ...]]] = {
            "obs": (f4, (rows, d)),
            "step": (f4, (rows, a + 2)),
            "flags": (u1, (rows,)),
            "row_episode": (i4, (rows,)),
            "ep_start": (i8, (n_slots,)),
            "ep_len": (i8, (n_slots,)),
            "ep_goal": (f4, (n_slots, g)),
        }
        if meta["version"] == 1:  # the staging area of the buffers that staged episodes
            n, steps = meta["n_envs"], meta["max_episode_steps"]
            specs["stage_obs"] = (f4, (n, steps + 1, d))
            specs["stage_action"] = (f4, (n, steps, a))
            specs["stage_reward"] = (f4, (n, steps))
            specs["stage_cost"] = (f4, (n, steps))
            specs["stage_collision"] = (b1, (n, steps))
            specs["stage_goal"] = (f4, (n, g))
            specs["stage_len"] = (i8, (n,))
        return specs

    @staticmethod
    def _read_metadata(path: Path, headers: Mapping[str, MemberHeader]) -> dict[str, Any]:
        """The file's metadata, parsed within bounds and with every number range-checked."""
        where = repr(str(path))
        head = headers.get("__metadata__")
        if head is None:
            raise ValueError(f"{where} is not a goal-her buffer file: no __metadata__ entry")
        if head.dtype.kind != "U" or head.shape != () or head.file_size > _MAX_METADATA_BYTES:
            raise ValueError(
                f"{where}: __metadata__ must be one string of at most {_MAX_METADATA_BYTES} "
                f"bytes, got dtype {head.dtype} shape {head.shape} ({head.file_size} bytes)"
            )
        try:
            with np.load(path, allow_pickle=False) as data:  # lazy: reads this member only
                text = str(data["__metadata__"])
            meta = json.loads(text)
        except RecursionError as err:
            raise ValueError(f"{where}: metadata JSON is nested too deeply") from err
        except (zipfile.BadZipFile, EOFError, OSError, ValueError) as err:
            raise ValueError(f"{where}: metadata is not readable JSON: {err}") from err
        if not isinstance(meta, Mapping) or meta.get("format") != _FORMAT:
            raise ValueError(f"{where} is not a goal-her buffer file (format tag missing)")
        version = meta.get("version")
        if type(version) is not int or version not in (1, _FORMAT_VERSION):
            raise ValueError(
                f"{where}: unsupported goal-her format version {version!r:.40} "
                f"(this library reads versions 1 and {_FORMAT_VERSION})"
            )
        out: dict[str, Any] = dict(meta)
        ranges = {**_META_RANGES, "n_envs": (1, 1 << 16)} if version == 1 else _META_RANGES
        for name, (lo, hi) in ranges.items():
            value = meta.get(name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise ValueError(
                    f"{where}: metadata field {name!r} must be an integer in [{lo}, {hi}], "
                    f"got {value!r:.40}"
                )
        for name in ("live", "free_slots"):
            value = meta.get(name)
            ok = isinstance(value, list) and all(
                type(v) is int and 0 <= v < meta["capacity"] for v in value
            )
            if not ok:
                raise ValueError(
                    f"{where}: metadata field {name!r} must be a list of slot numbers in "
                    f"[0, {meta['capacity']}), got {value!r:.60}"
                )
        label = meta.get("label")
        if label is not None and not isinstance(label, str):
            raise ValueError(f"{where}: metadata field 'label' must be text, got {label!r:.40}")
        relabel = meta.get("relabel")
        if not (
            isinstance(relabel, list)
            and len(relabel) == 3
            and all(type(v) in (int, float) for v in relabel)
        ):
            raise ValueError(
                f"{where}: metadata field 'relabel' must be 3 numbers, got {relabel!r:.60}"
            )
        return out

    @classmethod
    def load(
        cls,
        path: str | Path,
        *,
        compute_reward: ComputeReward | None = None,
        compute_terminated: ComputeTerminated | None = None,
        achieved_goal_fn: Callable[[FloatArray], FloatArray] | None = None,
        expect: Mapping[str, int | str] | None = None,
        max_bytes: int = 16 * 2**30,
    ) -> HerReplayBuffer:
        """Load a buffer written by :meth:`save`. The functions are not stored: pass them again.

        Before any array is read, the zip directory and every member's ``.npy`` header are
        checked against the file's own metadata (names, dtypes, shapes, declared sizes, at most
        ``max_bytes`` in all), and the metadata against ``expect`` (values of ``capacity``,
        ``obs_dim``, ``action_dim``, ``goal_dim``, ``max_episode_steps`` the
        caller requires; ``label``, the text given to :meth:`save`, too). Then the arrays are checked for finiteness and internal consistency.
        Anything else raises ``ValueError`` naming the file, the field and the value."""
        path = Path(path)
        where = repr(str(path))
        if not path.is_file():
            raise ValueError(f"replay buffer file {where} does not exist")
        headers = inspect_npz(path, stored_only=True)  # save() writes no compression
        meta = cls._read_metadata(path, headers)
        for name, value in (expect or {}).items():
            if meta.get(name) != value:
                raise ValueError(
                    f"{where}: the buffer's {name} is {meta.get(name)!r}, this run's is {value!r} "
                    "(a buffer from another run?)"
                )
        ep_start = headers.get("ep_start")
        n_slots = ep_start.shape[0] if ep_start is not None and len(ep_start.shape) == 1 else -1
        if not 0 <= n_slots <= meta["capacity"]:
            raise ValueError(f"{where}: array 'ep_start' has an invalid shape")
        specs = cls._array_specs(meta, n_slots)
        specs["__metadata__"] = (headers["__metadata__"].dtype, ())
        check_members(headers, specs, where, max_bytes=max_bytes)
        try:
            relabel = RelabelFractions(*meta["relabel"])
            buf = cls(
                meta["capacity"],
                meta["obs_dim"],
                meta["action_dim"],
                goal_dim=meta["goal_dim"],
                max_episode_steps=meta["max_episode_steps"],
                compute_reward=compute_reward,
                compute_terminated=compute_terminated,
                relabel=relabel,
                achieved_goal_fn=achieved_goal_fn,
            )
        except (KeyError, TypeError) as err:
            raise ValueError(f"{where}: metadata is incomplete or malformed: {err!r}") from err
        try:
            with np.load(path, allow_pickle=False) as data:
                contents = {k: data[k] for k in data.files if k != "__metadata__"}
        except (zipfile.BadZipFile, EOFError, OSError, ValueError) as err:
            raise ValueError(
                f"{where} is not a readable goal-her buffer file (truncated or foreign?): {err}"
            ) from err
        for name, arr in contents.items():
            if arr.dtype == np.float32 and not np.all(np.isfinite(arr)):
                raise ValueError(f"{where}: array {name!r} contains NaN or inf")
        buf._obs, buf._step, buf._flags = contents["obs"], contents["step"], contents["flags"]
        buf._row_episode = contents["row_episode"]
        buf._ep_start, buf._ep_len, buf._ep_goal = (
            contents["ep_start"],
            contents["ep_len"],
            contents["ep_goal"],
        )
        staged = contents.get("stage_len")  # version 1 only
        if staged is not None and np.any(staged != 0):
            raise ValueError(
                f"{where}: holds {int(np.count_nonzero(staged))} running episode(s) staged by "
                "a goal-her version that staged episodes; this one stores whole episodes only"
            )
        buf._head = meta["head"]
        buf._wrap_end = meta["wrap_end"]
        buf._n_rows = meta["n_rows"]
        buf._n_transitions = meta["n_transitions"]
        buf._live = deque(meta["live"])
        buf._free_slots = list(meta["free_slots"])
        buf._check_consistency(where)
        return buf

    def _check_consistency(self, where: str) -> None:
        """Cheap structural checks after loading, so corrupt files fail here, not in sample()."""
        live = np.fromiter(self._live, np.int64, len(self._live))
        n_slots = self._ep_start.shape[0]
        if live.size and (live.min() < 0 or live.max() >= n_slots):
            raise ValueError(f"{where}: episode table refers to slots outside 0..{n_slots - 1}")
        lengths = self._ep_len[live]
        starts = self._ep_start[live]
        if (
            np.any(lengths < 1)
            or np.any(starts < 0)
            or np.any(starts + lengths + 1 > self.capacity)
        ):
            raise ValueError(f"{where}: episode table holds episodes outside the ring")
        if int(lengths.sum()) != self._n_transitions or int((lengths + 1).sum()) != self._n_rows:
            raise ValueError(f"{where}: stored counts disagree with the episode table")
        slots = sorted([*live.tolist(), *self._free_slots])
        if slots != list(range(n_slots)):
            raise ValueError(
                f"{where}: the live and free episode slots must be 0..{n_slots - 1}, each once"
            )
        # every live episode owns exactly its rows: no two overlap, row_episode agrees
        owner = np.full(self.capacity, -1, np.int64)
        rows = np.repeat(starts, lengths + 1) + (
            np.arange(int((lengths + 1).sum()))
            - np.repeat(np.cumsum(lengths + 1) - (lengths + 1), lengths + 1)
        )
        owner[rows] = np.repeat(live, lengths + 1)
        if np.unique(rows).size != rows.size:
            raise ValueError(f"{where}: stored episodes overlap in the ring")
        if not np.array_equal(owner, self._row_episode):
            raise ValueError(f"{where}: row_episode disagrees with the episode table")
        if not (0 <= self._head <= self.capacity and 0 <= self._wrap_end <= self.capacity):
            raise ValueError(f"{where}: ring positions out of range")
        if int(np.count_nonzero(self._flags & _TRANSITION)) != self._n_transitions:
            raise ValueError(f"{where}: transition flags disagree with the episode table")
