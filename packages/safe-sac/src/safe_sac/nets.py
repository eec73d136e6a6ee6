"""Shared network primitives: the squashed Gaussian actor, the stacked-weight ensemble critic and
the polyak update. SAC, SAC-Lagrangian and SPEIS all build on these (never copies of them).

Initialisation takes an explicit ``torch.Generator`` so that one seed fixes the weights without
touching torch's global RNG.

Small networks on a CPU are bound by per-op dispatch, not FLOPs, so the ensemble critic keeps the
weights of all heads stacked as ``(heads, in, out)`` tensors and evaluates every head with one
batched matmul per layer (``torch.baddbmm``) instead of one module per head.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn

from safe_sac.features import GoalFrameFeatures

LOG_2PI = math.log(2.0 * math.pi)
LOG_2 = math.log(2.0)


def _check_sizes(name: str, sizes: Sequence[int]) -> tuple[int, ...]:
    out = tuple(int(s) for s in sizes)
    if any(s < 1 for s in out) or len(out) != len(sizes):
        raise ValueError(f"{name} must be positive integers, got {tuple(sizes)!r}")
    return out


def _uniform_(tensor: Tensor, bound: float, generator: torch.Generator) -> Tensor:
    """In-place U(-bound, bound), the default init of ``nn.Linear`` (bound = 1/sqrt(fan_in))."""
    with torch.no_grad():
        return tensor.uniform_(-bound, bound, generator=generator)


_ACTIVATIONS = {"relu": torch.relu, "tanh": torch.tanh}


class MLP(nn.Module):
    """Plain multilayer perceptron with explicit parameters (``F.linear``/``addmm``); ReLU (the
    default) or tanh between its layers."""

    def __init__(
        self,
        in_dim: int,
        hidden_sizes: Sequence[int],
        out_dim: int,
        *,
        generator: torch.Generator,
        activation: str = "relu",
    ) -> None:
        super().__init__()
        if activation not in _ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {sorted(_ACTIVATIONS)}, got {activation!r}"
            )
        self.activation = _ACTIVATIONS[activation]
        sizes = (
            _check_sizes("in_dim", [in_dim])
            + _check_sizes("hidden_sizes", hidden_sizes)
            + _check_sizes("out_dim", [out_dim])
        )
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(
                nn.Parameter(_uniform_(torch.empty(fan_in, fan_out), bound, generator))
            )
            self.biases.append(nn.Parameter(_uniform_(torch.empty(fan_out), bound, generator)))

    def forward(self, x: Tensor) -> Tensor:
        n = len(self.weights)
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.addmm(b, x, w)
            if i < n - 1:
                x = self.activation(x)
        return x


class SquashedGaussianActor(nn.Module):
    """π(a | s, g) = tanh(N(μ(x), diag σ(x)²)) with x = s ‖ g; actions lie in (-1, 1)^action_dim.

    ``log_std`` is clamped to ``log_std_bounds`` (SB3 uses (-20, 2)). The log-probability includes
    the tanh change-of-variables correction log(1 - tanh(u)²) = 2 (log 2 - u - softplus(-2u)),
    written in its numerically stable form.
    """

    def __init__(
        self,
        in_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        *,
        log_std_bounds: tuple[float, float] = (-20.0, 2.0),
        features: GoalFrameFeatures | None = None,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        lo, hi = (float(v) for v in log_std_bounds)
        if not lo < hi:
            raise ValueError(
                f"log_std_bounds must be (low, high) with low < high, got {log_std_bounds!r}"
            )
        self.in_dim = int(in_dim)
        self.action_dim = _check_sizes("action_dim", [action_dim])[0]
        self.log_std_bounds = (lo, hi)
        self.features = features
        extra = 0 if features is None else features.extra_dim
        self.net = MLP(in_dim + extra, hidden_sizes, 2 * self.action_dim, generator=generator)

    def distribution_params(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and clamped log-std of the pre-tanh Gaussian, each (B, action_dim)."""
        out = self.net(x if self.features is None else self.features(x))
        mean, log_std = out.split(self.action_dim, dim=-1)
        return mean, log_std.clamp(*self.log_std_bounds)

    def forward(
        self, x: Tensor, *, deterministic: bool = False, generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor]:
        """Reparameterised sample a = tanh(μ + σ ε) and its log-probability log π(a | x), shape (B,).

        With ``deterministic`` the action is tanh(μ) (log-prob of the mode, for diagnostics)."""
        mean, log_std = self.distribution_params(x)
        if deterministic:
            eps = torch.zeros_like(mean)
        else:
            eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        u = mean + log_std.exp() * eps
        return torch.tanh(u), squashed_log_prob(u, eps, log_std)

    def sample(
        self,
        x: Tensor,
        *,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
        noise: Tensor | None = None,
    ) -> Tensor:
        """An action only (no log-probability): the cheap path for acting in the env.

        Consumes the generator exactly like :meth:`forward` (one normal draw per action entry),
        unless ``noise`` (B, action_dim) gives the standard normal ε of tanh(μ + σ ε) itself
        (e.g. colored noise, :mod:`safe_sac.noise`); then the generator is not used."""
        mean, log_std = self.distribution_params(x)
        if deterministic:
            return torch.tanh(mean)
        if noise is None:
            eps = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
        else:
            if noise.shape != mean.shape:
                raise ValueError(
                    f"noise must have shape {tuple(mean.shape)}, got {tuple(noise.shape)}"
                )
            eps = noise.to(dtype=mean.dtype, device=mean.device)
        return torch.tanh(mean + log_std.exp() * eps)

    def log_prob(self, x: Tensor, action: Tensor, *, eps: float = 1e-6) -> Tensor:
        """log π(action | x) of given squashed actions (used e.g. by SPEIS' KL/prior terms)."""
        mean, log_std = self.distribution_params(x)
        a = action.clamp(-1.0 + eps, 1.0 - eps)
        u = torch.atanh(a)
        noise = (u - mean) / log_std.exp()
        return squashed_log_prob(u, noise, log_std)


def squashed_log_prob(u: Tensor, noise: Tensor, log_std: Tensor) -> Tensor:
    """log-density of tanh(u) for u = μ + σ·noise ~ N(μ, σ²): Gaussian term minus the tanh Jacobian."""
    gaussian = -0.5 * noise.square() - log_std - 0.5 * LOG_2PI
    jacobian = 2.0 * (LOG_2 - u - nn.functional.softplus(-2.0 * u))
    return (gaussian - jacobian).sum(dim=-1)


class EnsembleCritic(nn.Module):
    """``heads`` independent Q(x, a) networks evaluated together, ``(heads, B)``.

    The hidden and output layers are stacked as ``(heads, in, out)`` tensors, one
    ``torch.baddbmm`` per layer for all heads. The first layer of all heads is stored side by side
    as two matrices, ``(in_dim, heads·hidden)`` for the state-goal part and ``(action_dim,
    heads·hidden)`` for the action part, so that it is two ``addmm`` calls for all heads and the
    state-goal part can be shared between Q(s, a) and Q(s, π(s)) (:meth:`input_projection`).
    Parameter order (:meth:`flat_params`): ``weights`` = [W_state, W_action, W_1, ..., W_out],
    ``biases`` = [b_0 (heads·hidden,), b_1 (heads, 1, ·), ..., b_out (heads, 1, 1)].

    SAC uses 2 heads (twin reward critics); SAC-Lagrangian uses 4 (2 reward + 2 cost critics) in
    one ensemble, so one forward, one backward and one optimizer cover all of them.
    """

    def __init__(
        self,
        in_dim: int,
        action_dim: int,
        heads: int,
        hidden_sizes: Sequence[int] = (256, 256),
        *,
        features: GoalFrameFeatures | None = None,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        self.heads = _check_sizes("heads", [heads])[0]
        self.features = features
        # the first layer sees x and the goal-frame features appended to it
        self.in_dim = int(in_dim) + (0 if features is None else features.extra_dim)
        self.action_dim = _check_sizes("action_dim", [action_dim])[0]
        sizes = (
            _check_sizes("in_dim + action_dim", [self.in_dim + self.action_dim])
            + _check_sizes("hidden_sizes", hidden_sizes)
            + (1,)
        )
        self.hidden0 = sizes[1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for layer, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
            bound = 1.0 / math.sqrt(fan_in)
            w = _uniform_(torch.empty(self.heads, fan_in, fan_out), bound, generator)
            b = _uniform_(torch.empty(self.heads, 1, fan_out), bound, generator)
            if layer == 0:  # heads side by side: column h·hidden + j is unit j of head h
                side = w.permute(1, 0, 2).reshape(fan_in, self.heads * fan_out)
                self.weights.append(nn.Parameter(side[: self.in_dim].clone()))
                self.weights.append(nn.Parameter(side[self.in_dim :].clone()))
                self.biases.append(nn.Parameter(b.reshape(self.heads * fan_out).clone()))
            else:
                self.weights.append(nn.Parameter(w))
                self.biases.append(nn.Parameter(b))

    def _split(self, params: Sequence[Tensor] | None) -> tuple[list[Tensor], list[Tensor]]:
        if params is None:
            return list(self.weights), list(self.biases)
        n = len(self.weights)
        if len(params) != n + len(self.biases):
            raise ValueError(f"params must hold {n + len(self.biases)} tensors, got {len(params)}")
        return list(params[:n]), list(params[n:])

    def input_projection(self, x: Tensor, params: Sequence[Tensor] | None = None) -> Tensor:
        """The first layer's state-goal part (with its bias) for all heads, ``(B, heads·hidden)``.

        Q(s, a) and Q(s, π(s)) share it, so an update computes it once (see :meth:`forward`)."""
        weights, biases = self._split(params)
        if self.features is not None:
            x = self.features(x)
        return torch.addmm(biases[0], x, weights[0])

    def forward(
        self,
        x: Tensor,
        action: Tensor,
        params: Sequence[Tensor] | None = None,
        *,
        projection: Tensor | None = None,
        heads: int | None = None,
    ) -> Tensor:
        """Q-values of every head, ``(heads, B)``.

        ``params`` (weights then biases, as :meth:`flat_params`) replaces the module's own tensors;
        pass detached ones to differentiate only through the inputs (the actor loss).
        ``projection`` is a precomputed :meth:`input_projection` of ``x`` (detach it together
        with ``params``). ``heads=n`` evaluates only the first n heads (e.g. the reward critics
        of SAC-Lag's ensemble for a value function), ``(n, B)``, with the same weights."""
        weights, biases = self._split(params)
        n = self.heads if heads is None else int(heads)
        if not 1 <= n <= self.heads:
            raise ValueError(f"heads must be in [1, {self.heads}], got {heads!r}")
        cols = n * self.hidden0
        if projection is None:
            if self.features is not None:
                x = self.features(x)
            projection = torch.addmm(biases[0][:cols], x, weights[0][:, :cols])
        elif n < self.heads:
            projection = projection[:, :cols]
        h = torch.relu(torch.addmm(projection, action, weights[1][:, :cols]))
        h = h.view(h.shape[0], n, self.hidden0).transpose(0, 1)
        rest = list(zip(weights[2:], biases[1:], strict=True))
        for i, (w, b) in enumerate(rest):
            h = torch.baddbmm(b[:n], h, w[:n])
            if i < len(rest) - 1:
                h = torch.relu(h)
        return h.squeeze(-1)

    def flat_params(self) -> list[Tensor]:
        """Weights then biases, the order :meth:`forward`'s ``params`` expects."""
        return [*self.weights, *self.biases]

    def detached_params(self) -> list[Tensor]:
        """The parameters detached from autograd (the critic seen as a fixed function)."""
        return [p.detach() for p in self.flat_params()]

    def head_params(self, n: int) -> list[Tensor]:
        """Views of the first ``n`` heads' tensors, in :meth:`flat_params` order (e.g. a polyak
        update of the reward heads alone)."""
        if not 1 <= int(n) <= self.heads:
            raise ValueError(f"n must be in [1, {self.heads}], got {n!r}")
        cols = int(n) * self.hidden0
        w0, wa, *rest_w = self.weights
        b0, *rest_b = self.biases
        return [
            w0[:, :cols],
            wa[:, :cols],
            *(w[:n] for w in rest_w),
            b0[:cols],
            *(b[:n] for b in rest_b),
        ]


@torch.no_grad()
def polyak_update(target: Sequence[Tensor], source: Sequence[Tensor], tau: float) -> None:
    """θ_target ← (1 - τ) θ_target + τ θ_source, for all tensors in one fused foreach call."""
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"tau must be in [0, 1], got {tau!r}")
    target_list, source_list = list(target), list(source)
    if len(target_list) != len(source_list):
        raise ValueError(
            f"polyak_update: {len(target_list)} target tensors but {len(source_list)} source tensors"
        )
    torch._foreach_lerp_(target_list, source_list, tau)


def freeze(module: nn.Module) -> nn.Module:
    """Turn off gradients of a module's parameters (target networks) and return it."""
    for p in module.parameters():
        p.requires_grad_(False)
    return module
