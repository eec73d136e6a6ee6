"""safe_sac.optim.Adam: bit-identical to torch.optim.Adam, torch's state layout, no torch._dynamo."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from safe_sac.optim import Adam


def _params(seed: int, shapes: list[tuple[int, ...]]) -> list[torch.nn.Parameter]:
    g = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.randn(*s, generator=g)) for s in shapes]


def _loss(params: list[torch.nn.Parameter], x: torch.Tensor) -> torch.Tensor:
    total = torch.zeros(())
    for p in params:
        flat = p.reshape(-1)
        total = total + (torch.tanh(flat * x[: flat.numel()]) ** 2).sum() + flat.sum() * x[0]
    return total


def _run(opt: object, params: list[torch.nn.Parameter], xs: list[torch.Tensor], skip: int) -> None:
    for t, x in enumerate(xs):
        opt.zero_grad(set_to_none=True)  # type: ignore[attr-defined]
        # on `skip` steps one parameter gets no gradient (its state must not advance)
        used = params[:-1] if (t % 3 == skip and len(params) > 1) else params
        _loss(used, x).backward()  # type: ignore[no-untyped-call]
        opt.step()  # type: ignore[attr-defined]


shapes_st = st.lists(
    st.tuples(st.integers(1, 4), st.integers(1, 3)).map(tuple), min_size=1, max_size=3
)


@given(
    seed=st.integers(0, 2**16),
    shapes=shapes_st,
    lr=st.floats(1e-5, 1e-1),
    beta1=st.floats(0.0, 0.99),
    beta2=st.floats(0.5, 0.9999),
    eps=st.sampled_from([1e-8, 1e-6, 1e-3]),
    fused=st.sampled_from([True, None]),
    skip=st.integers(0, 2),
)
def test_adam_is_bit_identical_to_torch(
    seed: int,
    shapes: list[tuple[int, ...]],
    lr: float,
    beta1: float,
    beta2: float,
    eps: float,
    fused: bool | None,
    skip: int,
) -> None:
    ours, theirs = _params(seed, shapes), _params(seed, shapes)
    kwargs = {"lr": lr, "betas": (beta1, beta2), "eps": eps, "fused": fused}
    a, b = Adam(ours, **kwargs), torch.optim.Adam(theirs, **kwargs)  # type: ignore[arg-type]
    g = torch.Generator().manual_seed(seed + 1)
    xs = [torch.randn(16, generator=g) for _ in range(12)]
    _run(a, ours, xs, skip)
    _run(b, theirs, xs, skip)
    for p, q in zip(ours, theirs, strict=True):
        assert torch.equal(p, q)
    sa, sb = a.state_dict(), b.state_dict()
    assert sa["param_groups"] == sb["param_groups"]
    assert sa["state"].keys() == sb["state"].keys()
    for i, state in sb["state"].items():
        assert state.keys() == sa["state"][i].keys()
        for key, value in state.items():
            assert sa["state"][i][key].dtype == value.dtype
            assert torch.equal(sa["state"][i][key], value)


@pytest.mark.parametrize("fused", [True, None])
def test_torch_state_loads_and_continues_identically(fused: bool | None) -> None:
    """A checkpoint written by torch.optim.Adam continues bit-identically in Adam, and back."""
    shapes = [(3, 2), (2,)]
    g = torch.Generator().manual_seed(3)
    xs = [torch.randn(16, generator=g) for _ in range(10)]
    ref = _params(0, shapes)
    ref_opt = torch.optim.Adam(ref, lr=1e-2, fused=fused)
    _run(ref_opt, ref, xs, skip=0)

    first = _params(0, shapes)
    first_opt = torch.optim.Adam(first, lr=1e-2, fused=fused)
    _run(first_opt, first, xs[:5], skip=0)
    mine = [torch.nn.Parameter(p.detach().clone()) for p in first]
    mine_opt = Adam(mine, lr=1e-2, fused=fused)
    mine_opt.load_state_dict(first_opt.state_dict())
    _run(mine_opt, mine, xs[5:], skip=1)  # t restarts at 0: the reference skips t = 6, 9

    back = [torch.nn.Parameter(p.detach().clone()) for p in first]
    back_opt = torch.optim.Adam(back, lr=1e-2, fused=fused)
    back_opt.load_state_dict(_through_ours(first_opt))
    _run(back_opt, back, xs[5:], skip=1)
    for p, q, r in zip(mine, back, ref, strict=True):
        assert torch.equal(p, r)
        assert torch.equal(q, r)


def _through_ours(opt: torch.optim.Optimizer) -> dict[str, object]:
    """torch's state round-tripped through our Adam's load/save."""
    params = [p for group in opt.param_groups for p in group["params"]]
    clone = Adam(
        [torch.nn.Parameter(p.detach().clone()) for p in params],
        lr=opt.param_groups[0]["lr"],
        fused=opt.param_groups[0]["fused"],
    )
    clone.load_state_dict(opt.state_dict())
    return clone.state_dict()


def test_zero_grad() -> None:
    p = _params(0, [(2,)])
    opt = Adam(p)
    _loss(p, torch.ones(4)).backward()  # type: ignore[no-untyped-call]
    opt.zero_grad(set_to_none=False)
    assert p[0].grad is not None and torch.equal(p[0].grad, torch.zeros(2))
    opt.zero_grad()
    assert p[0].grad is None
    before = p[0].detach().clone()
    opt.step()  # no gradient: nothing moves, no state appears
    assert torch.equal(p[0], before) and opt.state_dict()["state"] == {}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"lr": -1.0}, "lr"),
        ({"lr": float("nan")}, "lr"),
        ({"betas": (0.9, 1.0)}, "betas"),
        ({"eps": -1e-8}, "eps"),
    ],
)
def test_bad_options_are_named(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Adam(_params(0, [(2,)]), **kwargs)  # type: ignore[arg-type]


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="empty"):
        Adam([])
    p = _params(0, [(2,)])[0]
    with pytest.raises(ValueError, match="more than once"):
        Adam([p, p])
    with pytest.raises(ValueError, match="does not require grad"):
        Adam([torch.zeros(2)])
    with pytest.raises(ValueError, match="floating-point"):
        Adam([torch.zeros(2, dtype=torch.int64)])


def test_foreign_state_is_refused() -> None:
    opt = Adam(_params(0, [(2,), (3,)]))
    other = torch.optim.Adam(_params(0, [(2,)]))
    with pytest.raises(ValueError, match="parameters"):
        opt.load_state_dict(other.state_dict())
    state = opt.state_dict()
    state["state"] = {5: {"step": torch.tensor(1.0), "exp_avg": 0, "exp_avg_sq": 0}}
    with pytest.raises(ValueError, match="fits no parameter"):
        opt.load_state_dict(state)
    state["state"] = {0: {"step": torch.tensor(1.0)}}
    with pytest.raises(ValueError, match="lacks"):
        opt.load_state_dict(state)


def test_training_steps_do_not_import_dynamo() -> None:
    code = (
        "import sys, torch\n"
        "from safe_sac.optim import Adam\n"
        "p = torch.nn.Parameter(torch.ones(3))\n"
        "for fused in (True, None):\n"
        "    o = Adam([p], lr=0.1, fused=fused)\n"
        "    (p * p).sum().backward(); o.step(); o.zero_grad(); o.load_state_dict(o.state_dict())\n"
        "print('torch._dynamo' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
