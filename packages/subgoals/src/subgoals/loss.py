"""The subgoal policy's update as a pure function: advantage-weighted regression onto candidates.

Paper (SPEIS, §Hierarchical Policy), after RIS (Chane-Sane et al. 2021, Eq. 6–8):

    ψ(s_g | s, g) = max(|V(s, s_g)|, |V(s_g, g)|)                       (paper Eq. value_function)
    A(s_g | s, g) = E_{s'_g ∼ π^H(·|s,g)}[ψ(s'_g | s, g)] − ψ(s_g | s, g)  (paper Eq. subgoal policy
                                                                          improvement)
    π^H ← argmax Σ_i w_i log π^H(c_i | s_i, g_i),  w = softmax(A / λ) over the batch,

where c_i are subgoal candidates drawn from the replay buffer. What RIS's and the authors' code do,
and what this module does by default:

* V is clipped to [v_clip_min, v_clip_max] ([−100, 0] in RIS, [−150, 0] in SPEIS) before |·|;
* the expectation over π^H is replaced by ψ at the policy's mean (``baseline="mean"``);
  ``baseline="samples"`` estimates it with draws from π^H instead;
* the softmax runs over the batch dimension (``dim=0``): the weights of one batch sum to 1, so
  candidates compete with the candidates of *other* (s, g) rows, not only with their own;
* V and the baseline carry no gradient; only log π^H(c | s, g) is differentiated;
* RIS and the authors write the loss as the batch *mean* of −w·log π; ``loss_reduction="sum"``
  (our default) drops the 1/B factor, which Adam all but ignores.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch

from subgoals._checks import check_batch, check_like, require_finite
from subgoals.config import SubgoalConfig
from subgoals.policy import (
    LaplaceSubgoalPolicy,
    draw_mixture,
    mixture_log_prob,
    top_component,
)

METRIC_PREFIX = "subgoal/"


@runtime_checkable
class ValueFunction(Protocol):
    """A goal-conditioned value function V(s, g) ≤ 0 (minus a discounted step count).

    Called with ``state`` and ``goal`` of shape (N, d), it returns (N,) (a trailing singleton,
    (N, 1), is accepted too). It is called under ``torch.no_grad()``. In SPEIS it is
    V(s, g) = Q_r(s, π(s, g), g) of the safe policy (an ensemble min, if you like); in RIS the
    same with its own actor and critic. Any callable of this signature (a function, an
    ``nn.Module``) will do.
    """

    def __call__(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor: ...


@dataclass(frozen=True)
class SubgoalLoss:
    """The loss to differentiate and the per-row quantities behind it (all but ``loss`` detached).

    ``loss`` is a scalar; the others have shape (B,).
    """

    loss: torch.Tensor
    """−Σ_i w_i log π^H(c_i | s_i, g_i) (divided by B for ``loss_reduction="mean"``)."""
    weights: torch.Tensor
    """w = softmax(A / λ) over the batch: non-negative, summing to 1."""
    advantage: torch.Tensor
    """A = ψ(baseline) − ψ(candidate): positive where the candidate beats the policy."""
    candidate_cost: torch.Tensor
    """ψ(c_i | s_i, g_i) of the candidates."""
    baseline_cost: torch.Tensor
    """ψ at the policy's mean (``baseline="mean"``) or its average over policy draws."""
    log_prob: torch.Tensor
    """log π^H(c_i | s_i, g_i), detached."""
    log_scale: torch.Tensor
    """Clamped log-scale of π^H, (B, d), detached."""
    clipped_fraction: torch.Tensor
    """Scalar: the fraction of V evaluations that fell outside [v_clip_min, v_clip_max]."""

    def metrics(self, extra: dict[str, torch.Tensor] | None = None) -> dict[str, float]:
        """Namespaced scalars for logging (one device sync in all); ``extra`` adds scalar tensors
        under the same prefix."""
        names_and_values: dict[str, torch.Tensor] = {
            "loss": self.loss.detach(),
            "weight_max": self.weights.max(),
            "weight_effective_sample_size": 1.0 / self.weights.square().sum(),
            "advantage_mean": self.advantage.mean(),
            "advantage_std": self.advantage.std(correction=0),
            "advantage_positive_fraction": (self.advantage > 0).float().mean(),
            "candidate_cost_mean": self.candidate_cost.mean(),
            "policy_cost_mean": self.baseline_cost.mean(),
            "log_prob_mean": self.log_prob.mean(),
            "log_scale_mean": self.log_scale.mean(),
            "value_clipped_fraction": self.clipped_fraction,
            **(extra or {}),
        }
        stacked = torch.stack([v.float().reshape(()) for v in names_and_values.values()]).cpu()
        return {
            METRIC_PREFIX + name: float(value)
            for name, value in zip(names_and_values, stacked.tolist(), strict=True)
        }


def evaluate_values(
    value_fn: ValueFunction, state: torch.Tensor, goal: torch.Tensor
) -> torch.Tensor:
    """Call ``value_fn`` on (N, d) inputs and check the answer's type and shape: a floating
    (N,) tensor ((N, 1) is flattened). Finiteness is left to the caller (one sync for all)."""
    n = state.shape[0]
    values = value_fn(state, goal)
    if not isinstance(values, torch.Tensor):
        raise TypeError(f"value_fn must return a torch.Tensor, got {type(values).__name__}")
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    if values.shape != (n,):
        raise ValueError(
            f"value_fn must return shape ({n},) (or ({n}, 1)) for {n} (state, goal) pairs, "
            f"got {tuple(values.shape)}"
        )
    if not values.is_floating_point():
        raise ValueError(f"value_fn must return a floating-point tensor, got dtype {values.dtype}")
    return values


def subgoal_cost(
    value_fn: ValueFunction,
    state: torch.Tensor,
    goal: torch.Tensor,
    subgoals: torch.Tensor,
    config: SubgoalConfig,
) -> tuple[torch.Tensor, torch.Tensor]:
    """ψ(s_g | s, g) = max(|clip V(s, s_g)|, |clip V(s_g, g)|) (paper Eq. value_function).

    ``state`` and ``goal`` are (B, d); ``subgoals`` is (M, B, d): M subgoals per row. All 2·M·B
    values come from **one** call of ``value_fn`` (fewer kernel launches than 2·M calls).
    Returns ψ of shape (M, B) and the fraction of V values that the clip changed (a scalar).
    Runs without gradient.
    """
    if state.ndim != 2 or goal.shape != state.shape:
        raise ValueError(
            f"state and goal must both have shape (B, d), got {tuple(state.shape)} and "
            f"{tuple(goal.shape)}"
        )
    if subgoals.ndim != 3 or subgoals.shape[1:] != state.shape:
        raise ValueError(
            f"subgoals must have shape (M, {state.shape[0]}, {state.shape[1]}), "
            f"got {tuple(subgoals.shape)}"
        )
    m, b, d = subgoals.shape
    with torch.no_grad():
        states = state.unsqueeze(0).expand(m, b, d)
        goals = goal.unsqueeze(0).expand(m, b, d)
        # First half: V(s, s_g); second half: V(s_g, g).
        query_state = torch.cat([states, subgoals], dim=0).reshape(2 * m * b, d)
        query_goal = torch.cat([subgoals, goals], dim=0).reshape(2 * m * b, d)
        values = evaluate_values(value_fn, query_state, query_goal)
        require_finite(value_fn_output=values)
        clipped = values.clamp(config.v_clip_min, config.v_clip_max)
        clipped_fraction = (clipped != values).float().mean()
        cost = clipped.abs().reshape(2, m, b).amax(dim=0)
    return cost, clipped_fraction


def compute_subgoal_loss(
    policy: LaplaceSubgoalPolicy,
    value_fn: ValueFunction,
    state: torch.Tensor,
    goal: torch.Tensor,
    candidates: torch.Tensor,
    config: SubgoalConfig,
    generator: torch.Generator | None = None,
) -> SubgoalLoss:
    """The AWR loss of the subgoal policy on one batch (no optimizer step; pure apart from
    ``generator``, which only ``baseline="samples"`` draws from).

    ``state``, ``goal`` (the HER-relabelled goal) and ``candidates`` (states sampled from the
    replay buffer, one per row) are floating (B, d) tensors on the policy's device.
    Raises ``ValueError`` on a wrong shape or a NaN/inf input or value.
    """
    d = policy.state_dim
    check_batch("state", state, d)
    batch = state.shape[0]
    check_batch("goal", goal, d, batch=batch)
    check_batch("candidates", candidates, d, batch=batch)
    check_like("candidates", candidates, policy.head.weight)
    require_finite(state=state, goal=goal, candidates=candidates)

    log_weights, means, log_scales = policy.mixture(state, goal)
    # the policy's predicted subgoal: its (most probable) component
    mean, log_scale = top_component(log_weights, means, log_scales)
    with torch.no_grad():
        if config.baseline == "mean":
            baseline_subgoals = mean.detach().unsqueeze(0)
        else:
            baseline_subgoals = draw_mixture(
                log_weights, means.detach(), log_scales.detach(), config.baseline_samples, generator
            )
        # Row 0: the candidates; rows 1..: the baseline's subgoals. One value call for all.
        cost, clipped_fraction = subgoal_cost(
            value_fn, state, goal, torch.cat([candidates.unsqueeze(0), baseline_subgoals]), config
        )
        candidate_cost = cost[0]
        baseline_cost = cost[1:].mean(dim=0)
        advantage = baseline_cost - candidate_cost
        weights = torch.softmax(advantage / config.temperature, dim=0)

    log_prob = mixture_log_prob(candidates, log_weights, means, log_scales)
    loss = -(weights * log_prob).sum()
    if config.loss_reduction == "mean":
        loss = loss / batch
    return SubgoalLoss(
        loss=loss,
        weights=weights,
        advantage=advantage,
        candidate_cost=candidate_cost,
        baseline_cost=baseline_cost,
        log_prob=log_prob.detach(),
        log_scale=log_scale.detach(),
        clipped_fraction=clipped_fraction,
    )
