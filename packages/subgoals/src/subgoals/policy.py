"""The Laplace subgoal policy π^H(s_g | s, g) of RIS and SPEIS.

Subgoals live in state space: the goal has the state's layout, and a subgoal s_g is used both as a
goal, V(s, s_g), and as a state, V(s_g, g). So one ``state_dim`` sizes the input (state‖goal,
2·state_dim) and the output (state_dim).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn
from torch.distributions import Categorical, Independent, Laplace, MixtureSameFamily

from subgoals._checks import check_batch, check_like, check_positive_int
from subgoals.config import SubgoalConfig


class LaplaceSubgoalPolicy(nn.Module):
    """π^H(s_g | s, g) = Laplace(μ(s, g), diag b(s, g)), an MLP on state‖goal (paper §Hierarchical
    Policy; RIS's high-level policy).

    The network outputs the mean μ and the log-scale log b; log b is clamped to
    [``log_scale_min``, ``log_scale_max``] (a hard clamp, as in RIS: no gradient flows through a
    clamped entry).

    With ``components`` = M > 1 (this repo's extension) π^H is a mixture
    Σ_m w_m(s, g) Laplace(μ_m(s, g), diag b_m(s, g)): the head also outputs M weight logits.
    :meth:`mixture` gives all components; :meth:`forward` and :meth:`mean` then give the
    most probable component's (μ, log b), the policy's single predicted subgoal. With M = 1 the
    network, its initialisation and every method are exactly those of the one-Laplace policy.

    Parameters are initialised from ``seed`` with a private generator (the same distribution as
    ``nn.Linear``'s default), so building a policy never touches torch's global RNG.
    """

    def __init__(
        self,
        state_dim: int,
        hidden_sizes: Sequence[int] = (256, 256),
        log_scale_min: float = -20.0,
        log_scale_max: float = 2.0,
        components: int = 1,
        *,
        seed: int = 0,
    ) -> None:
        super().__init__()
        check_positive_int("state_dim", state_dim)
        check_positive_int("components", components)
        hidden = tuple(hidden_sizes)
        if len(hidden) == 0 or any(
            isinstance(h, bool) or not isinstance(h, int) or h <= 0 for h in hidden
        ):
            raise ValueError(
                f"hidden_sizes must be a non-empty sequence of positive ints, got {hidden_sizes!r}"
            )
        if not (math.isfinite(log_scale_min) and math.isfinite(log_scale_max)) or not (
            log_scale_min < log_scale_max
        ):
            raise ValueError(
                f"log_scale_min must be < log_scale_max (both finite), got log_scale_min="
                f"{log_scale_min!r}, log_scale_max={log_scale_max!r}"
            )
        self.state_dim = state_dim
        self.hidden_sizes = hidden
        self.log_scale_min = float(log_scale_min)
        self.log_scale_max = float(log_scale_max)
        self.components = int(components)
        # nn.Linear draws a default initialisation from the global RNG; fork_rng restores that
        # state afterwards, and reset_parameters re-draws every weight from ``seed``.
        with torch.random.fork_rng(devices=[]):
            layers: list[nn.Module] = []
            width = 2 * state_dim
            for h in hidden:
                layers += [nn.Linear(width, h), nn.ReLU()]
                width = h
            self.trunk = nn.Sequential(*layers)
            # One head for mean and log-scale (RIS's two linear maps fused into one matmul);
            # a mixture adds its components' means and log-scales and one weight logit each.
            m = self.components
            self.head = nn.Linear(width, 2 * state_dim if m == 1 else m * (2 * state_dim + 1))
        self.reset_parameters(seed)

    @classmethod
    def from_config(
        cls, state_dim: int, config: SubgoalConfig, *, seed: int = 0
    ) -> LaplaceSubgoalPolicy:
        """Build the policy with the network sizes and log-scale bounds of ``config``."""
        return cls(
            state_dim,
            config.hidden_sizes,
            config.log_scale_min,
            config.log_scale_max,
            config.components,
            seed=seed,
        )

    @torch.no_grad()
    def reset_parameters(self, seed: int) -> None:
        """Re-draw all weights from a generator seeded with ``seed``: U(±1/√fan_in), which is the
        distribution of ``nn.Linear``'s default initialisation."""
        generator = torch.Generator(device="cpu").manual_seed(int(seed))
        for module in self.modules():
            if isinstance(module, nn.Linear):
                bound = 1.0 / math.sqrt(module.in_features)
                for param in (module.weight, module.bias):
                    draw = torch.empty(param.shape, dtype=param.dtype).uniform_(
                        -bound, bound, generator=generator
                    )
                    param.copy_(draw)

    # ------------------------------------------------------------------ forward
    def mixture(
        self, state: torch.Tensor, goal: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """All components: log-weights (B, M) (log-softmax of the logits; zeros for M = 1),
        means (B, M, state_dim) and clamped log-scales (B, M, state_dim)."""
        check_batch("state", state, self.state_dim)
        check_batch("goal", goal, self.state_dim, batch=state.shape[0])
        check_like("state", state, self.head.weight)
        check_like("goal", goal, self.head.weight)
        out = self.head(self.trunk(torch.cat([state, goal], dim=-1)))
        b, m, d = state.shape[0], self.components, self.state_dim
        if m == 1:
            log_weights = out.new_zeros(b, 1)
            params = out.reshape(b, 1, 2 * d)
        else:
            log_weights = torch.log_softmax(out[:, :m], dim=-1)
            params = out[:, m:].reshape(b, m, 2 * d)
        mean, log_scale = params.chunk(2, dim=-1)
        return log_weights, mean, log_scale.clamp(self.log_scale_min, self.log_scale_max)

    def forward(self, state: torch.Tensor, goal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean μ(s, g) and clamped log-scale log b(s, g), each (B, state_dim); for a mixture,
        those of each row's most probable component."""
        return top_component(*self.mixture(state, goal))

    def distribution(
        self, state: torch.Tensor, goal: torch.Tensor
    ) -> Independent[Laplace] | MixtureSameFamily:
        """π^H(· | s, g) as a torch distribution with event shape (state_dim,): its ``log_prob``
        sums over the subgoal's dimensions and returns (B,); for M = 1 ``base_dist`` is the
        per-dimension ``Laplace``, for M > 1 a ``MixtureSameFamily`` of such Laplaces."""
        log_weights, mean, log_scale = self.mixture(state, goal)
        if self.components == 1:
            return Independent(Laplace(mean[:, 0], log_scale[:, 0].exp(), validate_args=False), 1)
        return MixtureSameFamily(
            Categorical(logits=log_weights, validate_args=False),
            Independent(Laplace(mean, log_scale.exp(), validate_args=False), 1),
            validate_args=False,
        )

    def mean(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """The predicted subgoal μ(s, g), (B, state_dim) (the Laplace mean, median and mode; for
        a mixture, the most probable component's mean)."""
        mean: torch.Tensor = self(state, goal)[0]
        return mean

    def log_prob(
        self, state: torch.Tensor, goal: torch.Tensor, subgoal: torch.Tensor
    ) -> torch.Tensor:
        """log π^H(subgoal | s, g), summed over dimensions: (B,)."""
        check_batch("subgoal", subgoal, self.state_dim, batch=state.shape[0])
        check_like("subgoal", subgoal, self.head.weight)
        return mixture_log_prob(subgoal, *self.mixture(state, goal))

    def sample(
        self,
        state: torch.Tensor,
        goal: torch.Tensor,
        n: int = 1,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Draw ``n`` subgoals per row: a tensor of shape **(n, B, state_dim)** (torch's
        sample-shape-first layout; ``.transpose(0, 1)`` gives RIS's (B, n, state_dim)).

        Draws come from ``generator`` (on any device; the noise is moved to the policy's
        device); ``None`` uses torch's global generator, like ``torch.distributions``.
        The draw is reparameterised (gradients reach μ and b); call it under
        ``torch.no_grad()`` when, as in the SPEIS actor's KL term, subgoals are treated as data.
        """
        return draw_mixture(*self.mixture(state, goal), n, generator)


def top_component(
    log_weights: torch.Tensor, mean: torch.Tensor, log_scale: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(μ, log b) of each row's most probable component: (B, d) each, from (B, M), (B, M, d)
    (with one component, that component)."""
    index = log_weights.argmax(dim=-1)[:, None, None].expand(-1, 1, mean.shape[-1])
    return mean.gather(1, index)[:, 0], log_scale.gather(1, index)[:, 0]


def mixture_log_prob(
    value: torch.Tensor, log_weights: torch.Tensor, mean: torch.Tensor, log_scale: torch.Tensor
) -> torch.Tensor:
    """log Σ_m w_m Laplace(value | μ_m, b_m) for value (B, d), log-weights (B, M) and
    components (B, M, d): (B,). For M = 1 it is :func:`laplace_log_prob` exactly."""
    if mean.shape[1] == 1:
        return laplace_log_prob(value, mean[:, 0], log_scale[:, 0])
    per_component = laplace_log_prob(value.unsqueeze(1), mean, log_scale)  # (B, M)
    return torch.logsumexp(log_weights + per_component, dim=-1)


def draw_mixture(
    log_weights: torch.Tensor,
    mean: torch.Tensor,
    log_scale: torch.Tensor,
    n: int,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """``n`` draws per row from the Laplace mixture, (n, B, d): a component per draw from the
    weights, then that component's Laplace (reparameterised in μ and b, not in the choice),
    all noise from ``generator``. With one component there is no choice to draw: it is
    :func:`draw_laplace` exactly, the same random stream included."""
    check_positive_int("n", n)
    if mean.shape[1] == 1:
        return draw_laplace(mean[:, 0], log_scale[:, 0].exp(), n, generator)
    noise_device = generator.device if generator is not None else mean.device
    probs = log_weights.detach().exp().to(noise_device)
    choice = torch.multinomial(probs, n, replacement=True, generator=generator)  # (B, n)
    index = choice.T.to(mean.device)[:, :, None, None].expand(-1, -1, 1, mean.shape[-1])
    loc = mean.unsqueeze(0).expand(n, -1, -1, -1).gather(2, index)[:, :, 0]  # (n, B, d)
    scale = log_scale.exp().unsqueeze(0).expand(n, -1, -1, -1).gather(2, index)[:, :, 0]
    return draw_laplace(loc, scale, 1, generator)[0]


def laplace_log_prob(
    value: torch.Tensor, loc: torch.Tensor, log_scale: torch.Tensor
) -> torch.Tensor:
    """log Laplace(value | loc, exp(log_scale)) summed over the last dimension:
    Σ_j [−log 2 − log b_j − |x_j − μ_j| / b_j]. Works from log b directly (no exp/log round trip)."""
    per_dim = -math.log(2.0) - log_scale - (value - loc).abs() * torch.exp(-log_scale)
    return per_dim.sum(dim=-1)


def draw_laplace(
    loc: torch.Tensor, scale: torch.Tensor, n: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``n`` reparameterised draws from Laplace(loc, scale), shape (n, *loc.shape), using
    ``generator`` (any device) for the noise; ``torch.distributions`` cannot take a generator."""
    check_positive_int("n", n)
    noise_device = generator.device if generator is not None else loc.device
    eps = torch.finfo(loc.dtype).eps
    # Inverse CDF: u ~ U(-1, 1), x = loc − scale·sign(u)·log(1 − |u|).
    u = torch.empty((n, *loc.shape), dtype=loc.dtype, device=noise_device).uniform_(
        eps - 1.0, 1.0, generator=generator
    )
    u = u.to(loc.device)
    return loc - scale * u.sign() * torch.log1p(-u.abs())
