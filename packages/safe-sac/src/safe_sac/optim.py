"""Adam without ``torch.optim``: the same arithmetic, the same ``state_dict``, no ``torch._dynamo``.

``torch.optim.Adam`` imports ``torch._dynamo`` on its first ``add_param_group`` and on every
``step`` (the optimizer base class wraps them for ``torch.compile``). That import costs 1.7 s
with warm bytecode and 5–8 s without, before a training run's first env step, and it is the
larger part of the start-up of ``apps/train.py`` after ``import torch`` itself
(``benchmarks/bench_startup.py``). SafeNav compiles nothing, so :class:`Adam` does the update
itself:

* ``fused=True``: ``torch._fused_adam_``, the CPU/GPU kernel that ``torch.optim.Adam(...,
  fused=True)`` calls;
* otherwise the per-tensor update of ``torch.optim.Adam`` on the CPU (its ``foreach`` default
  there), op for op.

Both are bit-identical to ``torch.optim.Adam`` with the same options (``tests/test_optim.py``
steps them side by side), and :meth:`Adam.state_dict` has torch's layout (``state`` by parameter
index with ``step``, ``exp_avg`` and ``exp_avg_sq``; ``param_groups`` with torch's keys), so
checkpoints written with ``torch.optim.Adam`` load unchanged. Only what SafeNav uses exists: one
parameter group, no weight decay, no AMSGrad, no ``maximize``, real float parameters.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import torch
from torch import Tensor

__all__ = ["Adam", "AnyOptimizer"]


class Adam:
    """Adam (Kingma & Ba 2015) over one group of parameters; see the module docstring."""

    def __init__(
        self,
        params: Iterable[Tensor],
        lr: float = 1e-3,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        *,
        fused: bool | None = None,
    ) -> None:
        params = list(params)
        if not params:
            raise ValueError("Adam got an empty parameter list")
        if not (math.isfinite(lr) and lr >= 0.0):
            raise ValueError(f"lr must be finite and >= 0, got {lr!r}")
        if len(betas) != 2 or not all(0.0 <= b < 1.0 for b in betas):
            raise ValueError(f"betas must be two values in [0, 1), got {betas!r}")
        if not (math.isfinite(eps) and eps >= 0.0):
            raise ValueError(f"eps must be finite and >= 0, got {eps!r}")
        for i, p in enumerate(params):
            if not isinstance(p, Tensor) or not p.is_floating_point() or p.is_complex():
                raise ValueError(f"parameter {i} is not a real floating-point tensor")
            if not p.requires_grad:
                raise ValueError(f"parameter {i} does not require grad")
        if len({id(p) for p in params}) != len(params):
            raise ValueError("Adam got a parameter more than once")
        self.param_groups: list[dict[str, Any]] = [
            {
                "params": params,
                "lr": float(lr),
                "betas": (float(betas[0]), float(betas[1])),
                "eps": float(eps),
                "weight_decay": 0,
                "amsgrad": False,
                "maximize": False,
                "foreach": None,
                "capturable": False,
                "differentiable": False,
                "fused": True if fused else None,
                "decoupled_weight_decay": False,
            }
        ]
        self.state: dict[Tensor, dict[str, Tensor]] = {}

    @property
    def _params(self) -> list[Tensor]:
        params: list[Tensor] = self.param_groups[0]["params"]
        return params

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Drop (or zero) every parameter's gradient."""
        for p in self._params:
            if p.grad is None:
                continue
            if set_to_none:
                p.grad = None
            else:
                p.grad.detach_()
                p.grad.zero_()

    def _state_of(self, p: Tensor, fused: bool) -> dict[str, Tensor]:
        state = self.state.get(p)
        if state is None:
            step = (
                torch.zeros((), dtype=torch.float32, device=p.device)
                if fused
                else torch.tensor(0.0, dtype=torch.float32, device="cpu")
            )
            state = {
                "step": step,
                "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format),
            }
            self.state[p] = state
        return state

    @torch.no_grad()
    def step(self) -> None:
        """One Adam step on the parameters that have a gradient."""
        group = self.param_groups[0]
        lr, (beta1, beta2), eps = float(group["lr"]), group["betas"], float(group["eps"])
        fused = bool(group["fused"])
        params = [p for p in self._params if p.grad is not None]
        if not params:
            return
        states = [self._state_of(p, fused) for p in params]
        grads = [p.grad for p in params]
        if any(g is not None and g.is_sparse for g in grads):
            raise RuntimeError("Adam does not support sparse gradients")
        if fused:
            steps = [s["step"] for s in states]
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(
                params,
                grads,  # type: ignore[arg-type]
                [s["exp_avg"] for s in states],
                [s["exp_avg_sq"] for s in states],
                [],
                steps,
                amsgrad=False,
                lr=lr,
                beta1=beta1,
                beta2=beta2,
                weight_decay=0.0,
                eps=eps,
                maximize=False,
                grad_scale=None,
                found_inf=None,
            )
            return
        for param, grad, state in zip(params, grads, states, strict=True):
            assert grad is not None
            exp_avg, exp_avg_sq, step_t = state["exp_avg"], state["exp_avg_sq"], state["step"]
            step_t += 1
            exp_avg.lerp_(grad, 1 - beta1)
            exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            step = step_t.item()
            bias_correction1 = 1 - beta1**step
            bias_correction2 = 1 - beta2**step
            step_size = lr / bias_correction1
            denom = (exp_avg_sq.sqrt() / bias_correction2**0.5).add_(eps)
            param.addcdiv_(exp_avg, denom, value=-step_size)

    def state_dict(self) -> dict[str, Any]:
        """``torch.optim.Optimizer.state_dict``'s layout: ``state`` by parameter index (only the
        parameters that have stepped) and ``param_groups`` with ``params`` as indices."""
        index = {id(p): i for i, p in enumerate(self._params)}
        state = {index[id(p)]: dict(s) for p, s in self.state.items()}
        group = {k: v for k, v in self.param_groups[0].items() if k != "params"}
        group["params"] = list(range(len(self._params)))
        return {"state": state, "param_groups": [group]}

    def load_state_dict(self, state_dict: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` output (or ``torch.optim.Adam``'s); ``ValueError`` if it
        does not fit these parameters."""
        groups = state_dict.get("param_groups")
        if not isinstance(groups, list) or len(groups) != 1:
            raise ValueError("an Adam state must have exactly one param group")
        params = self._params
        if list(groups[0].get("params", [])) != list(range(len(params))):
            raise ValueError(
                f"the Adam state is for parameters {groups[0].get('params')!r}, "
                f"these are {list(range(len(params)))}"
            )
        raw_state = state_dict.get("state", {})
        if not isinstance(raw_state, Mapping):
            raise ValueError("an Adam state's 'state' must be a mapping")
        fused = bool(groups[0].get("fused"))
        new_state: dict[Tensor, dict[str, Tensor]] = {}
        for key, entry in raw_state.items():
            i = int(key)
            if not 0 <= i < len(params) or not isinstance(entry, Mapping):
                raise ValueError(f"the Adam state has an entry {key!r} that fits no parameter")
            missing = {"step", "exp_avg", "exp_avg_sq"} - set(entry)
            if missing:
                raise ValueError(f"the Adam state of parameter {i} lacks {sorted(missing)}")
            p = params[i]
            new_state[p] = {
                "step": torch.as_tensor(entry["step"], dtype=torch.float32)
                .detach()
                .clone()
                .to(p.device if fused else "cpu"),
                "exp_avg": torch.as_tensor(entry["exp_avg"]).detach().to(p).clone(),
                "exp_avg_sq": torch.as_tensor(entry["exp_avg_sq"]).detach().to(p).clone(),
            }
        group = dict(groups[0])
        group["params"] = params
        group["betas"] = tuple(group.get("betas", self.param_groups[0]["betas"]))
        self.param_groups = [group]
        self.state = new_state


AnyOptimizer = Adam | torch.optim.Optimizer
"""What the update steps and checkpoint helpers accept: this Adam, or any torch optimizer."""
