"""Input checks shared by the policy, the loss and the trainer (clear errors, never truncation)."""

from __future__ import annotations

import torch


def check_batch(name: str, value: object, dim: int, batch: int | None = None) -> torch.Tensor:
    """Check that ``value`` is a floating (B, dim) tensor (and B == ``batch`` if given).

    Shapes only (no device sync); finiteness is checked by :func:`require_finite`.
    """
    if not isinstance(value, torch.Tensor):
        raise TypeError(
            f"{name} must be a torch.Tensor of shape (batch, {dim}), got {type(value).__name__}; "
            "convert numpy arrays with torch.as_tensor(x, dtype=torch.float32)"
        )
    if value.ndim != 2 or value.shape[1] != dim:
        raise ValueError(f"{name} must have shape (batch, {dim}), got {tuple(value.shape)}")
    if value.shape[0] == 0:
        raise ValueError(f"{name} must hold at least one row, got shape {tuple(value.shape)}")
    if batch is not None and value.shape[0] != batch:
        raise ValueError(
            f"{name} must have {batch} rows like the state batch, got shape {tuple(value.shape)}"
        )
    if not value.is_floating_point():
        raise ValueError(f"{name} must be a floating-point tensor, got dtype {value.dtype}")
    return value


def require_finite(**tensors: torch.Tensor) -> None:
    """Raise ``ValueError`` naming the first tensor holding NaN or inf (one device sync in all)."""
    flags = torch.stack([torch.isfinite(t).all() for t in tensors.values()])
    if bool(flags.all()):
        return
    for name, tensor in tensors.items():
        if not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"{name} holds NaN or inf values")


def check_positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    return value


def check_like(name: str, value: torch.Tensor, reference: torch.Tensor) -> None:
    """Require ``value`` to share ``reference``'s dtype and device (the policy's parameters)."""
    if value.dtype != reference.dtype or value.device != reference.device:
        raise ValueError(
            f"{name} must be {reference.dtype} on {reference.device} like the policy, got "
            f"{value.dtype} on {value.device}; use .to(dtype=..., device=...) or move the policy"
        )
