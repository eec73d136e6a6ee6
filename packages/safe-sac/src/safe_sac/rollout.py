"""On-policy rollouts: the store an epoch's episodes go into, GAE for reward and cost, advantage
scaling and the running observation normaliser. Written once for every on-policy learner (CPO
first).

The :class:`~safe_sac.collector.Collector` hands each finished (or cut) episode to
:meth:`RolloutStore.add` as a *segment*: its T + 1 states, T actions, rewards and costs, and
whether it ended ``terminated`` (no bootstrap) or ``truncated`` (time limit or the epoch's end:
the value of its last state bootstraps). Values and log-probabilities are not recorded while
collecting: the policy does not change within an epoch, so :meth:`RolloutStore.finish` computes
them once, batched, from the stored states (the same numbers, one forward pass instead of one per
vector step).

GAE (Schulman et al. 2016) with δ_t = r_t + γ (1 − terminated_t) V(s_{t+1}) − V(s_t) and
A_t = δ_t + γλ A_{t+1} runs backwards over the segments padded to a (T_max, segments) grid, all
segments at once (:func:`gae`). The value targets are the λ-returns A_t + V(s_t).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from safe_sac.collector import StagedEpisode

__all__ = [
    "Rollout",
    "RolloutStore",
    "RunningNormalizer",
    "centre",
    "gae",
    "segment_gae",
    "standardise",
]


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    valid: np.ndarray,
    gamma: float,
    lam: float,
) -> np.ndarray:
    """GAE(γ, λ) advantages on a (T, B) grid of B padded segments (time first).

    ``values[t, j]`` = V(s_t), ``next_values[t, j]`` = V(s_{t+1}) of segment j; ``terminated[t,
    j]``: step t ended the episode (its successor's value is not used); ``valid[t, j]``: step t
    exists (each segment's steps come first, padding after). Returns A (T, B), 0 on padding."""
    r = np.asarray(rewards, np.float64)
    if not (r.shape == np.shape(values) == np.shape(next_values) == np.shape(terminated)):
        raise ValueError(
            "rewards, values, next_values and terminated must have one shape, got "
            f"{r.shape}, {np.shape(values)}, {np.shape(next_values)}, {np.shape(terminated)}"
        )
    keep = np.asarray(valid, bool)
    delta = r + gamma * (1.0 - np.asarray(terminated, np.float64)) * next_values - values
    delta = np.where(keep, delta, 0.0)
    out = np.zeros_like(delta)
    running = np.zeros(delta.shape[1:])
    for t in range(delta.shape[0] - 1, -1, -1):  # a loop over time only, all segments at once
        running = np.where(keep[t], delta[t] + gamma * lam * running, 0.0)
        out[t] = running
    return out


def segment_gae(
    lengths: np.ndarray,
    rewards: np.ndarray,
    state_values: np.ndarray,
    terminated: np.ndarray,
    gamma: float,
    lam: float,
) -> np.ndarray:
    """GAE of segments laid end to end: ``rewards`` (N,) of the segments' steps in order,
    ``state_values`` (N + S,) of their states (each segment's T_j + 1 states in order), and
    ``terminated`` (S,) per segment. Returns the advantages (N,) in the rewards' order."""
    lengths = np.asarray(lengths, np.int64)
    n_seg = lengths.size
    if np.any(lengths < 1):
        raise ValueError(f"every segment needs at least one step, got lengths {lengths.tolist()}")
    n = int(lengths.sum())
    if np.shape(rewards) != (n,) or np.shape(state_values) != (n + n_seg,):
        raise ValueError(
            f"{n_seg} segments of {n} steps need rewards ({n},) and state_values "
            f"({n + n_seg},), got {np.shape(rewards)} and {np.shape(state_values)}"
        )
    seg = np.repeat(np.arange(n_seg), lengths)
    step_start = np.cumsum(lengths) - lengths
    t = np.arange(n) - step_start[seg]
    state_index = step_start[seg] + seg + t  # segment j's states start after j earlier segments
    t_max = int(lengths.max())
    shape = (t_max, n_seg)
    grid_r, grid_v, grid_nv = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    grid_term, valid = np.zeros(shape, bool), np.zeros(shape, bool)
    values = np.asarray(state_values, np.float64)
    grid_r[t, seg] = rewards
    grid_v[t, seg] = values[state_index]
    grid_nv[t, seg] = values[state_index + 1]
    valid[t, seg] = True
    last = t == lengths[seg] - 1
    grid_term[t[last], seg[last]] = np.asarray(terminated, bool)[seg[last]]
    adv = gae(grid_r, grid_v, grid_nv, grid_term, valid, gamma, lam)
    out: np.ndarray = adv[t, seg]
    return out


def standardise(x: Tensor) -> Tensor:
    """(x − mean) / std (reward advantages)."""
    return (x - x.mean()) / (x.std(unbiased=False) + 1e-8)


def centre(x: Tensor) -> Tensor:
    """x − mean, not scaled (cost advantages: their scale is the cost's, which the constraint
    compares with its limit)."""
    return x - x.mean()


class RunningNormalizer:
    """Running mean and variance of the policy inputs (Chan et al.'s parallel update), applied as
    clip((x − μ) / sqrt(σ² + ε), ±clip). Its three tensors go into the learner's checkpoint."""

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8) -> None:
        self.mean = torch.zeros(dim, dtype=torch.float64)
        self.var = torch.ones(dim, dtype=torch.float64)
        self.count = torch.zeros((), dtype=torch.float64)
        self.clip = float(clip)
        self.eps = float(eps)

    def __call__(self, x: Tensor) -> Tensor:
        scale = torch.sqrt(self.var + self.eps)
        out = (x.to(torch.float64) - self.mean) / scale
        return out.clamp(-self.clip, self.clip).to(x.dtype)

    def update(self, x: Tensor) -> None:
        """Fold a batch (n, dim) into the running statistics."""
        x = x.detach().to(torch.float64).reshape(-1, self.mean.numel())
        n = x.shape[0]
        if n == 0:
            return
        batch_mean = x.mean(0)
        batch_var = x.var(0, unbiased=False)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean = self.mean + delta * (n / total)
        self.var = (
            self.var * self.count + batch_var * n + delta**2 * self.count * n / total
        ) / total
        self.count = total

    def tensors(self, prefix: str) -> dict[str, Tensor]:
        return {
            f"{prefix}mean": self.mean.clone(),
            f"{prefix}var": self.var.clone(),
            f"{prefix}count": self.count.clone(),
        }

    def load(self, tensors: Mapping[str, Tensor], prefix: str) -> None:
        """Restore :meth:`tensors`; ``ValueError`` naming a missing or misshapen entry."""
        for name, like in (("mean", self.mean), ("var", self.var), ("count", self.count)):
            key = f"{prefix}{name}"
            if key not in tensors or tuple(tensors[key].shape) != tuple(like.shape):
                raise ValueError(f"checkpoint has no {key!r} entry of shape {tuple(like.shape)}")
        mean, var = tensors[f"{prefix}mean"], tensors[f"{prefix}var"]
        count = tensors[f"{prefix}count"]
        if not (torch.isfinite(mean).all() and (var >= 0).all() and count >= 0):
            raise ValueError(f"checkpoint {prefix!r} statistics are not finite / non-negative")
        self.mean = mean.to(torch.float64).clone()
        self.var = var.to(torch.float64).clone()
        self.count = count.to(torch.float64).clone()


@dataclass(frozen=True)
class Rollout:
    """One epoch's data for an on-policy update, flat over its N steps (float32 tensors).

    ``obs`` are the raw policy inputs s ‖ g (the learner normalises them); ``log_prob`` the
    behaviour policy's; ``reward_advantage`` standardised, ``cost_advantage`` mean-centred;
    ``reward_return`` / ``cost_return`` the critics' λ-return targets."""

    obs: Tensor
    action: Tensor
    log_prob: Tensor
    reward_advantage: Tensor
    cost_advantage: Tensor
    reward_return: Tensor
    cost_return: Tensor
    mean_episode_cost: float | None
    """The mean cost of the episodes that ended in the epoch (None: none ended)."""
    segments: int
    """Episodes and episode pieces (cut at the epoch's end) in it."""
    mean_episode_length: float | None = None
    """The mean length of the episodes that ended in the epoch (None: none ended, or not
    given)."""

    def __len__(self) -> int:
        return int(self.obs.shape[0])


LogProb = Callable[[Tensor, Tensor], Tensor]
"""(inputs (n, d), actions (n, a)) -> log π(a | x) (n,) of the behaviour policy."""
Values = Callable[[Tensor], tuple[Tensor, Tensor]]
"""inputs (m, d) -> (V_r(x) (m,), V_c(x) (m,))."""


class RolloutStore:
    """The episode sink of an on-policy epoch: keeps every segment the collector hands over."""

    def __init__(self, goal_dim: int) -> None:
        self.goal_dim = int(goal_dim)
        self._states: list[np.ndarray] = []
        self._goals: list[np.ndarray] = []
        self._actions: list[np.ndarray] = []
        self._rewards: list[np.ndarray] = []
        self._costs: list[np.ndarray] = []
        self._terminated: list[bool] = []

    def __len__(self) -> int:
        """Steps stored."""
        return int(sum(len(a) for a in self._actions))

    def add(self, episode: StagedEpisode, terminated: bool, truncated: bool) -> None:
        """The collector's episode sink (copies the views it is handed)."""
        if len(episode.actions) == 0:
            return
        self._states.append(np.array(episode.states, np.float32))
        self._goals.append(np.array(episode.goal, np.float32))
        self._actions.append(np.array(episode.actions, np.float32))
        self._rewards.append(np.array(episode.rewards, np.float64))
        self._costs.append(np.array(episode.costs, np.float64))
        self._terminated.append(bool(terminated) and not bool(truncated))

    def clear(self) -> None:
        self.__init__(self.goal_dim)  # type: ignore[misc]

    def finish(
        self,
        log_prob_of: LogProb,
        values_of: Values,
        *,
        gamma: float,
        lam: float,
        cost_gamma: float,
        cost_lam: float,
        mean_episode_cost: float | None,
        device: torch.device | str = "cpu",
        mean_episode_length: float | None = None,
    ) -> Rollout:
        """The epoch's :class:`Rollout` (then the store is empty): the behaviour log-probabilities
        and the values of every stored state in one batched call each (under no grad), GAE for
        reward and cost."""
        if not self._actions:
            raise ValueError("the rollout is empty: no step was collected in this epoch")
        lengths = np.array([len(a) for a in self._actions], np.int64)
        n_seg = lengths.size
        # every state of every segment (T_j + 1 each), with its episode's goal
        states = np.concatenate(self._states)
        goals = np.repeat(np.stack(self._goals), lengths + 1, axis=0)
        inputs = np.concatenate((states, goals), axis=1) if self.goal_dim else states
        seg = np.repeat(np.arange(n_seg), lengths)
        step_start = np.cumsum(lengths) - lengths
        step_state = step_start[seg] + seg + (np.arange(seg.size) - step_start[seg])
        x_all = torch.as_tensor(inputs, device=device)
        x_steps = x_all[torch.as_tensor(step_state, device=device)]
        actions = torch.as_tensor(np.concatenate(self._actions), device=device)
        with torch.no_grad():
            log_prob = log_prob_of(x_steps, actions)
            v_r, v_c = values_of(x_all)
        v_r_states = v_r.double().cpu().numpy()
        v_c_states = v_c.double().cpu().numpy()
        rewards, costs = np.concatenate(self._rewards), np.concatenate(self._costs)
        term = np.asarray(self._terminated, bool)
        adv_r = segment_gae(lengths, rewards, v_r_states, term, gamma, lam)
        adv_c = segment_gae(lengths, costs, v_c_states, term, cost_gamma, cost_lam)
        ret_r = adv_r + v_r_states[step_state]
        ret_c = adv_c + v_c_states[step_state]

        def t(a: np.ndarray) -> Tensor:
            return torch.as_tensor(a, dtype=torch.float32, device=device)

        rollout = Rollout(
            obs=x_steps.float(),
            action=actions,
            log_prob=log_prob.float(),
            reward_advantage=standardise(t(adv_r)),
            cost_advantage=centre(t(adv_c)),
            reward_return=t(ret_r),
            cost_return=t(ret_c),
            mean_episode_cost=mean_episode_cost,
            segments=n_seg,
            mean_episode_length=mean_episode_length,
        )
        self.clear()
        return rollout
