"""The shared pieces of one learner update: a gradient step with optional clipping, and the one
helper that turns an update's named scalar tensors into its ``dict[str, float]`` metrics."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import torch
from torch import Tensor, nn

from safe_sac.optim import AnyOptimizer

__all__ = ["ClipSpec", "clip_grad_norms", "gradient_step", "scalar_metrics"]

ClipSpec = tuple[str, nn.Module, float | None]
"""(name, module, max global L2 norm or None = no clipping) of one clipped gradient."""


def clip_grad_norms(clips: Iterable[ClipSpec]) -> dict[str, float]:
    """Clip each module's gradient to its limit (those that have one); returns the norms before
    clipping as ``train/<name>_grad_norm`` (only for the clipped modules)."""
    out: dict[str, float] = {}
    for name, module, limit in clips:
        if limit is not None:
            norm = torch.nn.utils.clip_grad_norm_(module.parameters(), limit)
            out[f"train/{name}_grad_norm"] = float(norm)
    return out


def gradient_step(
    loss: Tensor, optimizers: Sequence[AnyOptimizer], clips: Iterable[ClipSpec] = ()
) -> dict[str, float]:
    """Zero the optimizers' gradients, backpropagate ``loss``, clip (:func:`clip_grad_norms`),
    then step the optimizers in the given order; returns the clipped gradients' norms."""
    for optimizer in optimizers:
        optimizer.zero_grad(set_to_none=True)
    loss.backward()  # type: ignore[no-untyped-call]
    norms = clip_grad_norms(clips)
    for optimizer in optimizers:
        optimizer.step()
    return norms


def scalar_metrics(values: Mapping[str, Tensor]) -> dict[str, float]:
    """``{name: float}`` from named scalar tensors (any device, detached), with one conversion
    for all of them instead of one device sync per metric."""
    if not values:
        return {}
    stacked = torch.stack([v.detach().reshape(()).float().cpu() for v in values.values()])
    return dict(zip(values, stacked.tolist(), strict=True))
